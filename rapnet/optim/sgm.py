"""Semi-global matching (Hirschmüller 2008) on any cost volume.

``sgm(cv, p1, p2, paths)`` returns the aggregated volume S = sum_r L_r (same shape, same
d_min; +inf kept where the input was +inf), ready for WTA, subpixel and LR checks.
+inf input costs are replaced by the largest finite cost before aggregation so that
paths run through image borders without overflowing. :func:`sgm_winners` aggregates and
picks the winners in one pass, without the float sum.

Backends: ``numba`` (the default), the own int16 kernels of :mod:`rapnet.optim._sgm_kernels`
(16 AVX2 lanes), which match a plain-Python reference of the recurrence exactly for
integer costs (tests/optim/test_sgm.py) and were several times faster than libsgm when
measured; ``libsgm`` (CNES, C++) where the package is installed (8 paths, constant
penalties). ``python -m rapnet.bench.sgm`` times them; figures in docs/performance.md.

The fused census + SGM path of the census-sgm presets reads census codes, so it lives
in :mod:`rapnet.fused`, which may use both :mod:`rapnet.cost` and this package.
"""

from __future__ import annotations

import threading

import numpy as np

from rapnet.errors import ConfigError, ShapeError, ValueRangeError
from rapnet.optim._sgm_kernels import Q_BOUND, combine, finite_max, quantise, sgm_pass, winners_masked, winners_q
from rapnet.types import CostVolume

__all__ = ["sgm", "sgm_winners", "sgm_scale", "sgm_winners_int16", "PATHS_4", "PATHS_8"]

PATHS_4 = ((0, 1), (0, -1), (1, 0), (-1, 0))
PATHS_8 = PATHS_4 + ((1, 1), (1, -1), (-1, 1), (-1, -1))


def _finite_cost(cost: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    inf = np.isinf(cost)
    if not inf.any():
        return cost, None
    finite_max = float(cost[~inf].max()) if (~inf).any() else 0.0
    return np.where(inf, np.float32(finite_max), cost).astype(np.float32, copy=False), inf


_SUBPIXEL_CODES = {None: 0, "parabola": 1, "equiangular": 2}  # the winner kernels' ``method``


def _subpixel_code(subpixel: str | None) -> int:
    if subpixel not in _SUBPIXEL_CODES:
        raise ConfigError(f"unknown subpixel method {subpixel!r}; known: parabola, equiangular")
    return _SUBPIXEL_CODES[subpixel]


def _checked_guide(cv: CostVolume, p1: float, p2: float, paths: int, p2_gamma: float,
                   guide: np.ndarray | None) -> np.ndarray:
    """Check the SGM parameters; the guide for the kernels (a (1, 1) dummy for constant P2)."""
    if paths not in (4, 8):
        raise ConfigError(f"SGM paths must be 4 or 8, got {paths!r}")
    if not (0 <= p1 <= p2):
        raise ValueRangeError(f"SGM penalties need 0 <= P1 <= P2, got P1={p1}, P2={p2}")
    if p2_gamma < 0:
        raise ValueRangeError(f"p2_gamma must be >= 0, got {p2_gamma}")
    if p2_gamma == 0:
        return np.zeros((1, 1), np.float32)
    if guide is None:
        raise ConfigError("p2_gamma > 0 needs a guide image (the left image, grey)")
    guide = np.asarray(guide, np.float32)
    if guide.shape != cv.shape[:2]:
        raise ShapeError(f"SGM guide must be (H, W) = {cv.shape[:2]}, got {guide.shape}")
    return guide


def sgm(
    cv: CostVolume,
    p1: float = 8.0,
    p2: float = 32.0,
    paths: int = 8,
    p2_gamma: float = 0.0,
    guide: np.ndarray | None = None,
    backend: str = "numba",
) -> CostVolume:
    """Aggregate a cost volume along 4 or 8 paths with SGM penalties.

    Args:
        cv: CostVolume (H, W, D).
        p1: penalty for a disparity change of one pixel between neighbours (cost units).
        p2: penalty for larger jumps (cost units, >= p1).
        paths: 4 (horizontal and vertical) or 8 (plus diagonals).
        p2_gamma: > 0 adapts P2 to the guide image: P2 / (1 + |I(p) - I(p-r)| / gamma),
            never below P1 (jumps are cheaper across edges); 0 keeps P2 constant.
        guide: grey (H, W) image for the adaptive P2 (required when p2_gamma > 0).
        backend: "numba" (default) or "libsgm".

    Returns:
        CostVolume (H, W, D) of aggregated costs, +inf where the input was +inf.
    """
    guide = _checked_guide(cv, p1, p2, paths, p2_gamma, guide)
    if backend == "numba":
        S = _sgm_numba(cv.cost, guide, float(p1), float(p2), float(p2_gamma), paths)
    elif backend == "libsgm":
        cost, inf = _finite_cost(cv.cost)
        S = _sgm_libsgm(cost, float(p1), float(p2), paths, p2_gamma)
        if inf is not None:
            S[inf] = np.inf
    else:
        raise ConfigError(f"unknown SGM backend {backend!r}; known: numba, libsgm")
    return CostVolume(S, cv.d_min)


def sgm_winners(
    cv: CostVolume, p1: float = 8.0, p2: float = 32.0, paths: int = 8, p2_gamma: float = 0.0,
    guide: np.ndarray | None = None, subpixel: str | None = "parabola", want_right: bool = False,
    right_lo: int = 0, cap: float | None = None, ranges: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`sgm` + winners (+ subpixel) of any volume, without the aggregated float volume.

    The same winners as ``wta.winners(sgm(cv, ...))`` (ties included) and the same
    subpixel fit up to float rounding (the fit reads the integer sums instead of their
    float32 copies divided by the scale: offsets agree within 1e-5 px), in one pass
    after the sweeps instead of the float sum, its checks and two passes over it.

    Args:
        cv, p1, p2, paths, p2_gamma, guide: as :func:`sgm` (numba backend).
        subpixel: None, "parabola" or "equiangular".
        want_right: also return the right-view WTA indices (for an LR check).
        right_lo: <= 0; the right view covers columns [right_lo, W): a region's right
            pixels left of its first column too (their candidates inside the region).
        cap: max(0, the largest finite cost of ``cv``) when the caller knows it (e.g.
            :func:`rapnet.runtime.correlation.correlation_cost`'s ``row_max``); saves a
            pass over the volume.
        ranges: (lo, hi) int arrays (W,) when the +inf samples follow the column rule
            (finite iff lo[x] <= i < hi[x] in every row, e.g.
            :func:`rapnet.runtime.correlation.finite_ranges`); the winners then do not
            read the float volume.

    Returns:
        (float32 (H, W) disparities, NaN where every sample is +inf; int32 (H, W -
        right_lo) right indices (column j is right pixel j + right_lo), -1 where none,
        or None without ``want_right``).
    """
    if right_lo > 0:
        raise ValueRangeError(f"right_lo must be <= 0 (columns left of the volume), got {right_lo}")
    g = _checked_guide(cv, p1, p2, paths, p2_gamma, guide)
    method = _subpixel_code(subpixel)
    W = cv.shape[1]
    lo = hi = None
    if ranges is not None:
        lo, hi = (np.ascontiguousarray(r, np.int64) for r in ranges)
        if lo.shape != (W,) or hi.shape != (W,):
            raise ShapeError(f"ranges must be two ({W},) arrays, got {lo.shape} and {hi.shape}")
    fwd, bwd, _ = _quantised_sweeps(cv.cost, g, p1, p2, p2_gamma, paths, cap)
    disp, right = winners_masked(cv.cost, fwd, bwd, int(cv.d_min), method, bool(want_right), int(right_lo), lo, hi)
    return disp, (right if want_right else None)


def sgm_scale(cap: float, p2: float) -> float:
    """Quantisation scale of the int16 kernels: (cap + P2) * scale <= Q_BOUND.

    An integer when possible, so integer costs and penalties stay exact.
    """
    top = max(float(cap) + float(p2), 1e-12)
    s = Q_BOUND / top
    return float(np.floor(s)) if s >= 1.0 else s


def _sweeps(q, guide, p1q, p2q, gamma, paths):
    """The two int16 sweeps (forward in this thread, backward in a second one)."""
    args = (guide, paths == 8, np.int16(p1q), np.int16(p2q), np.float32(gamma))
    fwd, bwd = np.empty_like(q), np.empty_like(q)
    worker = threading.Thread(target=sgm_pass, args=(q, bwd, args[0], False) + args[1:])
    worker.start()
    try:
        sgm_pass(q, fwd, args[0], True, *args[1:])
    finally:
        worker.join()
    return fwd, bwd


def _quantised_sweeps(cost, guide, p1, p2, gamma, paths, cap=None):
    """Quantise the float costs to int16 (``cap``: their largest finite value, found when
    None) and sweep; returns (forward sums, backward sums, scale)."""
    cap = float(finite_max(cost)) if cap is None else float(cap)
    scale = sgm_scale(cap, p2)
    q = quantise(cost, np.float32(cap), np.float32(scale))
    fwd, bwd = _sweeps(q, guide, round(p1 * scale), round(p2 * scale), max(float(gamma), 0.0), paths)
    return fwd, bwd, scale


def _sgm_numba(cost, guide, p1, p2, gamma, paths) -> np.ndarray:
    """Quantise to int16, sweep, and return the float32 sum (+inf kept)."""
    fwd, bwd, scale = _quantised_sweeps(cost, guide, p1, p2, gamma, paths)
    return combine(cost, fwd, bwd, np.float32(scale))


def sgm_winners_int16(
    q: np.ndarray, d_min: int, scale: float, p1: float, p2: float, paths: int = 8, p2_gamma: float = 0.0,
    guide: np.ndarray | None = None, subpixel: str | None = "parabola",
) -> tuple[np.ndarray, np.ndarray]:
    """Fused SGM for int16 costs already scaled (e.g. :func:`rapnet.cost.census.census_int16`).

    Aggregates like :func:`sgm` and picks the winners without building the float volume:
    the fast path of StereoMatcher for census + SGM. Only disparities whose right pixel
    lies inside the image compete.

    Args:
        q: int16 (H, W, D) costs times ``scale``; (max cost + P2) * scale <= Q_BOUND.
        d_min: disparity of index 0.
        p1, p2: penalties in unscaled cost units.
        subpixel: None, "parabola" or "equiangular".

    Returns:
        (float32 (H, W) left disparities, NaN where none; int32 (H, W) right WTA indices).
    """
    if paths not in (4, 8):
        raise ConfigError(f"SGM paths must be 4 or 8, got {paths!r}")
    g = np.zeros((1, 1), np.float32) if guide is None or p2_gamma <= 0 else np.asarray(guide, np.float32)
    fwd, bwd = _sweeps(q, g, round(p1 * scale), round(p2 * scale), p2_gamma, paths)
    return winners_q(fwd, bwd, int(d_min), _subpixel_code(subpixel), np.float32(scale))


def _sgm_libsgm(cost, p1, p2, paths, gamma) -> np.ndarray:
    try:
        import c_libsgm
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise ConfigError("SGM backend 'libsgm' needs the libsgm package (pip install rapnet[sgm])") from exc
    if paths != 8 or gamma > 0:
        raise ConfigError("the libsgm backend supports 8 paths with constant penalties only")
    H, W, _ = cost.shape
    p1a = np.full((H, W, 8), p1, np.float32)
    p2a = np.full((H, W, 8), p2, np.float32)
    dirs = np.array(PATHS_8, np.int32)
    out = c_libsgm.sgm_api(cost, p1a, p2a, dirs, np.inf, np.ones((H, W), np.float32), False, False)
    return np.ascontiguousarray(out["cv"], np.float32)
