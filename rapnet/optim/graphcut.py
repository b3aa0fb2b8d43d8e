"""Global energy minimisation by graph cuts: alpha-expansion (Boykov, Veksler & Zabih 2001).

Minimises E(d) = sum_p C(p, d_p) + lam * sum_{(p,q) 4-neighbours} V(d_p, d_q) with
V = |d_p - d_q| (L1, optionally truncated at ``tau``) or V = [d_p != d_q] (Potts), both
metrics, so each expansion move is a single s-t min cut (PyMaxflow). Meant for small
crops (a detected object's ROI): each cycle runs one max-flow per disparity.
"""

from __future__ import annotations

import numpy as np

from rapnet.errors import ConfigError, ShapeError, ValueRangeError
from rapnet.optim.wta import index_to_disparity, wta_index
from rapnet.types import CostVolume, Disparity

__all__ = ["graphcut", "energy", "SMOOTHNESS"]

SMOOTHNESS = ("l1", "potts")
MAX_PIXELS = 512 * 512


def _v(a: np.ndarray, b: np.ndarray, smoothness: str, tau: float) -> np.ndarray:
    if smoothness == "potts":
        return (a != b).astype(np.float64)
    return np.minimum(np.abs(a - b).astype(np.float64), tau)


def energy(labels: np.ndarray, data: np.ndarray, lam: float, smoothness: str = "l1", tau: float = np.inf) -> float:
    """E of an integer label map (H, W) under data costs (H, W, D) (finite)."""
    e = np.take_along_axis(data, labels[:, :, None], 2).sum(dtype=np.float64)
    e += lam * _v(labels[:, 1:], labels[:, :-1], smoothness, tau).sum()
    e += lam * _v(labels[1:, :], labels[:-1, :], smoothness, tau).sum()
    return float(e)


def _expand(labels: np.ndarray, alpha: int, data: np.ndarray, lam: float, smoothness: str, tau: float) -> np.ndarray:
    """One alpha-expansion move; returns the new label map (x=1: switch to alpha)."""
    import maxflow

    H, W = labels.shape
    # unary: cost if node keeps its label (x=0) / takes alpha (x=1)
    keep = np.take_along_axis(data, labels[:, :, None], 2)[:, :, 0].astype(np.float64)
    take = data[:, :, alpha].astype(np.float64)
    u0, u1 = keep.copy(), take.copy()
    g = maxflow.Graph[float]()
    nodes = g.add_grid_nodes((H, W))
    for axis in (0, 1):
        a = labels[:-1, :] if axis == 0 else labels[:, :-1]
        b = labels[1:, :] if axis == 0 else labels[:, 1:]
        e00 = lam * _v(a, b, smoothness, tau)
        e01 = lam * _v(a, np.full_like(b, alpha), smoothness, tau)
        e10 = lam * _v(np.full_like(a, alpha), b, smoothness, tau)
        # E(xp, xq) = e00 + (e10 - e00) xp + (e11 - e10) xq + A (1 - xp) xq, e11 = 0
        A = np.maximum(e01 + e10 - e00, 0.0)
        p_sl = (slice(0, H - 1), slice(None)) if axis == 0 else (slice(None), slice(0, W - 1))
        q_sl = (slice(1, H), slice(None)) if axis == 0 else (slice(None), slice(1, W))
        u0[p_sl] += e00
        u1[p_sl] += e10
        u1[q_sl] -= e10
        weights = np.zeros((H, W))
        weights[p_sl] = A
        structure = np.zeros((3, 3))
        structure[(2, 1) if axis == 0 else (1, 2)] = 1
        g.add_grid_edges(nodes, weights=weights, structure=structure, symmetric=False)
    # a node on the sink side (segment True, x=1) pays its source capacity
    shift = np.minimum(u0, u1)
    g.add_grid_tedges(nodes, u1 - shift, u0 - shift)
    g.maxflow()
    switch = g.get_grid_segments(nodes)
    out = labels.copy()
    out[switch] = alpha
    return out


def graphcut(
    cv: CostVolume, lam: float = 20.0, smoothness: str = "l1", tau: float | None = None, cycles: int = 3
) -> Disparity:
    """Alpha-expansion on a (small) cost volume, starting from the WTA labels.

    Args:
        cv: CostVolume (H, W, D), H*W <= 512*512; +inf costs are replaced by a large finite.
        lam: weight of the smoothness term (cost units per pixel of disparity change).
        smoothness: "l1" (|dp - dq|, truncated at ``tau`` if given) or "potts".
        cycles: full sweeps over all labels (stops early when the energy stops falling).

    Returns:
        Disparity (H, W), integer valued.
    """
    if smoothness not in SMOOTHNESS:
        raise ConfigError(f"unknown smoothness {smoothness!r}; known: {', '.join(SMOOTHNESS)}")
    if lam < 0 or cycles < 1 or (tau is not None and tau <= 0):
        raise ValueRangeError(f"graphcut needs lam >= 0, cycles >= 1, tau > 0; got {lam}, {cycles}, {tau}")
    H, W, D = cv.shape
    if H * W > MAX_PIXELS:
        raise ShapeError(f"graph cuts are for small crops: at most {MAX_PIXELS} pixels, got {H}x{W}; crop first")
    data = cv.cost.astype(np.float64)
    inf = ~np.isfinite(data)
    big = (float(data[~inf].max()) if (~inf).any() else 0.0) + 4.0 * lam * max(D, 1) + 1.0
    data[inf] = big
    t = np.inf if tau is None else float(tau)
    labels = np.maximum(wta_index(CostVolume(data.astype(np.float32), cv.d_min)), 0)
    e = energy(labels, data, lam, smoothness, t)
    for _ in range(cycles):
        e_start = e
        for alpha in range(D):
            cand = _expand(labels, alpha, data, lam, smoothness, t)
            e_c = energy(cand, data, lam, smoothness, t)
            if e_c < e - 1e-9:
                labels, e = cand, e_c
        if e >= e_start - 1e-9:
            break
    out = index_to_disparity(labels.astype(np.int32), cv.d_min)
    out[inf.all(axis=2)] = np.nan
    return Disparity(out)
