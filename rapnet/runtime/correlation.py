"""Correlation of feature maps over disparities in numpy (no torch), straight to costs.

The score of disparity ``d`` at left pixel ``(x, y)`` is ``<fl[:, y, x], fr[:, y, x - d]>``
(as :mod:`rapnet.nets.correlation`). Two implementations, equal to float rounding:

* ``blas``: for each block of ``block`` left columns, one batched matrix product over all
  rows, ``(H, bw, C) @ (H, C, bw + D - 1)`` (numpy / OpenBLAS), scores the block against
  the right *strip* it can reach; a numba pass (parallel over rows) then reads the ``D``
  diagonals each left pixel needs and writes the final cost.
* ``fused`` (default): one numba pass, parallel over rows, accumulates each pixel's ``D``
  scores channel by channel as a vector over disparities (the right row is contiguous in
  x) and turns them into costs at once. No BLAS.

Both write the cost directly (log-softmax, +inf outside the right image, scale); the
``(H, W, D)`` score volume is never stored. ``fused`` is the default: ``blas`` slows
down badly when OpenBLAS's spinning threads fight numba's for the cores, while
``fused`` runs steadily, and no tiling of the products alone (numpy/OpenBLAS or
onnxruntime's MatMul, or inside the ONNX graph: ``rapnet bench --suite speed``) beat
the fused pass with its costs. Its form (each row's features copied to row-local arrays,
four channels per pass, a vectorised exp) follows measurements; a kernel vectorised over
x instead of d and explicit register tiles spill in numba. Figures: docs/performance.md.
With ``aggregate`` the box mean of the costs is taken in the same pass (a ring of k cost
rows per chunk of rows), so the raw volume is never stored either.

Right features may cover another column range than the left ones (the ROI path matches a
box against a wider right crop): ``right_x0`` says where the right map starts, in the
left map's column coordinates, and ``right_limits`` which right columns are inside the
full image (outside them the cost is +inf, as for a full frame).

>>> import numpy as np
>>> fl = np.ones((2, 1, 3), np.float32); fr = fl.copy()
>>> correlation_cost(fl, fr, 0, 2, output="neg_score")[0]
array([[-2., inf],
       [-2., -2.],
       [-2., -2.]], dtype=float32)
"""

from __future__ import annotations

from typing import Optional

import numba
import numpy as np

from rapnet.errors import ShapeError, ValueRangeError

__all__ = ["OUTPUTS", "correlation_cost", "finite_ranges"]

OUTPUTS = ("neg_log_softmax", "neg_score", "one_minus_prob")


_POW2 = np.array([2.0 ** k for k in range(-127, 1)], np.float32)  # 2**k at index k + 127


@numba.njit(cache=True, inline="always", fastmath=True)
def _exp_neg(x, pow2):  # pragma: no cover - compiled
    """exp(x) for x <= 0 in float32 (Cephes polynomial, relative error < 3e-7); 0 below -87."""
    if x < -87.0:
        return np.float32(0.0)
    k = np.floor(x * np.float32(1.44269504) + np.float32(0.5))
    r = x - k * np.float32(0.693359375) - k * np.float32(-2.12194440e-4)
    y = ((((np.float32(1.9875691500e-4) * r + np.float32(1.3981999507e-3)) * r
           + np.float32(8.3334519073e-3)) * r + np.float32(4.1665795894e-2)) * r
         + np.float32(1.6666665459e-1)) * r + np.float32(5.0000001201e-1)
    return (y * r * r + r + np.float32(1.0)) * pow2[np.int64(k) + 127]


@numba.njit(cache=True, parallel=True, fastmath=True)
def _diagonals_to_cost(S, out, x0, D, d_min, lo_x, hi_x, mode, scale, pow2):  # pragma: no cover - compiled
    """out[y, x0 + a, i] = cost of S[y, a, a + D - 1 - i]; +inf where x - d is outside [lo_x, hi_x)."""
    H, bw, _ = S.shape
    inf = np.float32(np.inf)
    for y in numba.prange(H):
        for a in range(bw):
            x = x0 + a
            # valid i: lo_x <= x - d_min - i < hi_x
            i_lo = max(0, x - d_min - hi_x + 1)
            i_hi = min(D, x - d_min - lo_x + 1)
            row = out[y, x]
            if i_hi <= i_lo:
                for i in range(D):
                    row[i] = inf
                continue
            for i in range(i_lo):
                row[i] = inf
            for i in range(i_hi, D):
                row[i] = inf
            if mode == 1:
                for i in range(i_lo, i_hi):
                    row[i] = -S[y, a, a + D - 1 - i] * scale
                continue
            seg = S[y, a, a + D - i_hi:a + D - i_lo]  # seg[n - 1 - j] is index i_lo + j
            n = seg.size
            m = seg[0]
            for j in range(1, n):
                m = max(m, seg[j])
            tot = np.float32(0.0)
            for j in range(n):
                tot += _exp_neg(seg[j] - m, pow2)
            lse = m + np.float32(np.log(tot))
            if mode == 0:
                for j in range(n):
                    row[i_lo + j] = (lse - seg[n - 1 - j]) * scale
            else:
                for j in range(n):
                    row[i_lo + j] = (np.float32(1.0) - _exp_neg(seg[n - 1 - j] - lse, pow2)) * scale


@numba.njit(cache=True, inline="always", fastmath=True)
def _exp_parts(x, pf, ki):  # pragma: no cover - compiled
    """exp(x[k]) = pf[k] * ki.view(float32)[k] for x <= 0, in loops that vectorise.

    The Cephes polynomial of :func:`_exp_neg` with 2**k built from its exponent bits
    instead of a table; x is clamped at -87 (exp < 2e-38 there, below float32 rounding
    of any sum it joins: each sum here holds a 1).
    """
    for k in range(x.size):
        v = max(x[k], np.float32(-87.0))
        kk = np.floor(v * np.float32(1.44269504) + np.float32(0.5))
        r = v - kk * np.float32(0.693359375) - kk * np.float32(-2.12194440e-4)
        y = ((((np.float32(1.9875691500e-4) * r + np.float32(1.3981999507e-3)) * r
               + np.float32(8.3334519073e-3)) * r + np.float32(4.1665795894e-2)) * r
             + np.float32(1.6666665459e-1)) * r + np.float32(5.0000001201e-1)
        pf[k] = y * r * r + r + np.float32(1.0)
        ki[k] = (np.int32(kk) + np.int32(127)) << np.int32(23)


@numba.njit(cache=True, inline="always", fastmath=True)
def _pixel_scores(lv, Rr, j0, b, C4):  # pragma: no cover - compiled
    """b[k] = <lv, Rr[:, j0 + k]>, four channels per pass over b (C4 = C rounded down to 4)."""
    n = b.size
    C = lv.size
    for k in range(n):
        b[k] = 0.0
    for c in range(0, C4, 4):
        l0, l1, l2, l3 = lv[c], lv[c + 1], lv[c + 2], lv[c + 3]
        r0, r1 = Rr[c, j0:j0 + n], Rr[c + 1, j0:j0 + n]
        r2, r3 = Rr[c + 2, j0:j0 + n], Rr[c + 3, j0:j0 + n]
        for k in range(n):
            b[k] += l0 * r0[k] + l1 * r1[k] + l2 * r2[k] + l3 * r3[k]
    for c in range(C4, C):
        lc, rc = lv[c], Rr[c, j0:j0 + n]
        for k in range(n):
            b[k] += lc * rc[k]


@numba.njit(cache=True, inline="always", fastmath=True)
def _row_cost(fl, fr, y, d_min, lo_x, hi_x, rx0, mode, scale, fill, Lr, Rr, buf, t, pf, ki, orow):  # pragma: no cover
    """Row ``y`` of the cost volume into ``orow`` (W, D); ``fill`` where x - d is outside.

    Copies the row's features to row-local arrays (left (W, C), right (C, Wr):
    contiguous, cache-resident); for each left pixel the D scores accumulate as a vector
    over disparities (the right row is contiguous in x, so this vectorises), then
    become costs with a vectorised exp.
    """
    C, _, W = fl.shape
    Wr = fr.shape[2]
    D = orow.shape[1]
    C4 = C - C % 4
    pw = ki.view(np.float32)
    for c in range(C):
        for x in range(W):
            Lr[x, c] = fl[c, y, x]
        for j in range(Wr):
            Rr[c, j] = fr[c, y, j]
    for x in range(W):
        i_lo = max(0, x - d_min - hi_x + 1)
        i_hi = min(D, x - d_min - lo_x + 1)
        row = orow[x]
        if i_hi <= i_lo:
            for i in range(D):
                row[i] = fill
            continue
        n = i_hi - i_lo
        b = buf[:n]  # b[k] pairs with i = i_hi - 1 - k
        _pixel_scores(Lr[x], Rr, x - d_min - (i_hi - 1) - rx0, b, C4)
        for i in range(i_lo):
            row[i] = fill
        for i in range(i_hi, D):
            row[i] = fill
        seg = row[i_lo:i_hi]
        if mode == 1:
            for k in range(n):
                seg[n - 1 - k] = -b[k] * scale
            continue
        m = b[0]
        for k in range(n):
            m = max(m, b[k])
        tn = t[:n]
        for k in range(n):
            tn[k] = b[k] - m
        _exp_parts(tn, pf, ki)
        tot = np.float32(0.0)
        for k in range(n):
            tot += pf[k] * pw[k]
        lse = m + np.float32(np.log(tot))
        if mode == 0:
            for k in range(n):
                seg[n - 1 - k] = (lse - b[k]) * scale
            continue
        for k in range(n):
            tn[k] = b[k] - lse
        _exp_parts(tn, pf, ki)
        for k in range(n):
            seg[n - 1 - k] = (np.float32(1.0) - pf[k] * pw[k]) * scale


@numba.njit(cache=True, inline="always", fastmath=True)
def _row_max(orow, ilo, ihi):  # pragma: no cover - compiled
    """max(0, largest cost of a row over each column's finite range [ilo[x], ihi[x]))."""
    m = np.float32(0.0)
    for x in range(orow.shape[0]):
        o = orow[x]
        for i in range(ilo[x], ihi[x]):
            m = max(m, o[i])
    return m


@numba.njit(cache=True, parallel=True, fastmath=True)
def _fused_cost(fl, fr, d_min, D, lo_x, hi_x, rx0, mode, scale, out, ilo, ihi, rowmax):  # pragma: no cover
    """Scores and costs in one pass, rows in parallel; no BLAS (see the module docstring).

    ``rowmax[y]`` receives the row's largest finite cost (>= 0).
    """
    C, H, W = fl.shape
    for y in numba.prange(H):
        _row_cost(fl, fr, y, d_min, lo_x, hi_x, rx0, mode, scale, np.float32(np.inf),
                  np.empty((W, C), np.float32), np.empty((C, fr.shape[2]), np.float32), np.empty(D, np.float32),
                  np.empty(D, np.float32), np.empty(D, np.float32), np.empty(D, np.int32), out[y])
        rowmax[y] = _row_max(out[y], ilo, ihi)


@numba.njit(cache=True, parallel=True, fastmath=True)
def _fused_box_cost(fl, fr, d_min, D, lo_x, hi_x, rx0, mode, k, scale, chunks, out, ilo, ihi, rowmax):  # pragma: no cover
    """Costs and their k x k box mean (times ``scale``) in one pass; +inf outside.

    Row chunks in parallel; each keeps the raw cost rows its output rows need in a ring
    of k rows (computing k // 2 rows beyond each chunk edge twice), so the raw volume is
    never stored. The finite samples follow the column rule (x - d inside the right map),
    so each window's count is (rows in it) x (columns in it where d is valid). The sums
    run in the order of :func:`rapnet.runtime.cost.box_aggregate`: the same numbers.
    ``ilo``, ``ihi``: :func:`finite_ranges`; ``rowmax[y]``: the row's largest finite cost.
    """
    C, H, W = fl.shape
    r = k // 2
    inf = np.float32(np.inf)
    cols = np.zeros((W, D), np.float32)  # columns of each x's window where index i is valid
    for x in range(W):
        for xx in range(max(0, x - r), min(W, x + r + 1)):
            for i in range(ilo[xx], ihi[xx]):
                cols[x, i] += np.float32(1.0)
    for ch in numba.prange(chunks):
        y0, y1 = ch * H // chunks, (ch + 1) * H // chunks
        ring = np.zeros((k, W, D), np.float32)
        Lr, Rr = np.empty((W, C), np.float32), np.empty((C, fr.shape[2]), np.float32)
        buf, t, pf, ki = np.empty(D, np.float32), np.empty(D, np.float32), np.empty(D, np.float32), np.empty(D, np.int32)
        vs = np.empty((W, D), np.float32)
        for yy in range(max(0, y0 - r), min(H, y1 + r)):
            _row_cost(fl, fr, yy, d_min, lo_x, hi_x, rx0, mode, np.float32(1.0), np.float32(0.0),
                      Lr, Rr, buf, t, pf, ki, ring[yy % k])
            ready = range(yy - r, yy - r + 1) if yy < H - 1 else range(yy - r, H)  # rows whose window is complete
            for y in ready:
                if y < y0 or y >= y1:
                    continue
                a, b = max(0, y - r), min(H, y + r + 1)
                vs[:] = 0.0
                for q in range(a, b):
                    src = ring[q % k]
                    for x in range(W):
                        s, v = vs[x], src[x]
                        for i in range(D):
                            s[i] += v[i]
                rows = np.float32(b - a)
                orow = out[y]
                for x in range(W):
                    o, c = orow[x], cols[x]
                    for i in range(D):
                        o[i] = 0.0
                    for xx in range(max(0, x - r), min(W, x + r + 1)):
                        s = vs[xx]
                        for i in range(D):
                            o[i] += s[i]
                    for i in range(D):
                        o[i] = o[i] / (rows * c[i]) * scale
                    for i in range(ilo[x]):
                        o[i] = inf
                    for i in range(ihi[x], D):
                        o[i] = inf
                rowmax[y] = _row_max(orow, ilo, ihi)


def finite_ranges(width: int, d_min: int, d_max: int, right_x0: int = 0, right_width: Optional[int] = None,
                  right_limits: Optional[tuple[int, int]] = None) -> tuple[np.ndarray, np.ndarray]:
    """Index range ``[lo[x], hi[x])`` of the finite costs of each column of :func:`correlation_cost`'s volume.

    The column rule: disparity index i of left-map column x is finite iff its right column
    ``x - d_min - i`` lies inside the right map and ``right_limits`` (the same in every
    row). Arguments as :func:`correlation_cost`'s (``right_width``: the right map's width,
    default ``width``).

    Returns:
        (lo, hi): int64 (width,) each, ``0 <= lo <= hi <= d_max - d_min``.
    """
    lo_x, hi_x = _limits(int(right_x0), int(width if right_width is None else right_width), right_limits)
    D = int(d_max) - int(d_min)
    x = np.arange(int(width), dtype=np.int64)
    lo = np.clip(x - int(d_min) - hi_x + 1, 0, D)
    hi = np.maximum(lo, np.clip(x - int(d_min) - lo_x + 1, 0, D))
    return lo, hi


def _limits(right_x0: int, right_width: int, right_limits) -> tuple[int, int]:
    lo_x, hi_x = right_limits if right_limits is not None else (right_x0, right_x0 + right_width)
    return max(int(lo_x), right_x0), min(int(hi_x), right_x0 + right_width)


def correlation_cost(fl: np.ndarray, fr: np.ndarray, d_min: int, d_max: int,
                     output: str = "neg_log_softmax", scale: float = 1.0, block: int = 64,
                     right_x0: int = 0, right_limits: Optional[tuple[int, int]] = None,
                     method: str = "fused", aggregate: int = 1,
                     row_max: Optional[np.ndarray] = None) -> np.ndarray:
    """Cost volume of two feature maps over disparities ``[d_min, d_max)``.

    Args:
        fl: (C, H, W) left features, float32.
        fr: (C, H, Wr) right features; right column ``j`` is left-map column ``right_x0 + j``.
        d_min, d_max: integer disparity range.
        output: ``neg_log_softmax`` (-log p(d) over the valid disparities), ``neg_score``
            (minus the dot product) or ``one_minus_prob`` (1 - p(d)).
        scale: multiplies the cost, > 0.
        block: left columns per matrix product (``method="blas"``).
        right_x0: offset of the right map (see above); 0 for a full frame.
        right_limits: ``[lo, hi)`` right columns (left-map coordinates) inside the image;
            default the right map's extent ``[right_x0, right_x0 + Wr)``.
        method: ``"fused"`` (default: numba, scores and costs in one pass, no BLAS) or
            ``"blas"`` (numpy's batched matrix products per column block, then the numba
            cost pass); see the module docstring for the measurement that chose.
        aggregate: odd side k of a box mean of the costs per disparity (1 = none), then
            ``scale``: the numbers of :func:`rapnet.runtime.cost.box_aggregate` on the
            unscaled costs, computed in the same pass (``method="fused"`` only).
        row_max: float32 (H,) array that receives each row's largest finite cost (at
            least 0; what :func:`rapnet.optim._sgm_kernels.finite_max` would find, for
            free; ``method="fused"`` only).

    Returns:
        float32 (H, W, D), lower is better, +inf where the right pixel is outside.
    """
    if fl.ndim != 3 or fr.ndim != 3 or fl.shape[:2] != fr.shape[:2]:
        raise ShapeError(f"expected (C, H, W) feature maps of equal C and H, got {fl.shape} and {fr.shape}")
    if output not in OUTPUTS:
        raise ValueRangeError(f"unknown cost output {output!r}; expected one of {', '.join(OUTPUTS)}")
    d_min, d_max = int(d_min), int(d_max)
    if d_max <= d_min:
        raise ValueRangeError(f"need d_min < d_max (range [d_min, d_max)), got {d_min}, {d_max}")
    if not scale > 0:
        raise ValueRangeError(f"cost scale must be > 0, got {scale}")
    C, H, W = fl.shape
    Wr, D = fr.shape[2], d_max - d_min
    lo_x, hi_x = _limits(int(right_x0), Wr, right_limits)
    mode = OUTPUTS.index(output)
    if row_max is not None and (row_max.shape != (H,) or row_max.dtype != np.float32 or method != "fused"):
        raise ValueRangeError(f"row_max must be a float32 ({H},) array (method fused), got {row_max.shape} "
                              f"{row_max.dtype}, method {method!r}")
    if method == "fused":
        ilo, ihi = finite_ranges(W, d_min, d_max, right_x0, Wr, right_limits)
        rm = row_max if row_max is not None else np.empty(H, np.float32)
    if isinstance(aggregate, bool) or int(aggregate) != aggregate or aggregate < 1 or aggregate % 2 == 0:
        raise ValueRangeError(f"cost aggregate window must be odd and >= 1, got {aggregate}")
    if aggregate > 1:
        if method != "fused":
            raise ValueRangeError(f"aggregate > 1 is computed by the fused method only, got method {method!r}")
        out = np.empty((H, W, D), np.float32)
        chunks = min(H, 4 * max(1, numba.get_num_threads()))
        _fused_box_cost(np.ascontiguousarray(fl, np.float32), np.ascontiguousarray(fr, np.float32), d_min, D,
                        lo_x, hi_x, int(right_x0), mode, int(aggregate), np.float32(scale), chunks, out, ilo, ihi, rm)
        return out
    if method == "fused":
        out = np.empty((H, W, D), np.float32)
        _fused_cost(np.ascontiguousarray(fl, np.float32), np.ascontiguousarray(fr, np.float32), d_min, D,
                    lo_x, hi_x, int(right_x0), mode, np.float32(scale), out, ilo, ihi, rm)
        return out
    if method != "blas":
        raise ValueRangeError(f"unknown correlation method {method!r}; expected fused or blas")
    left = np.ascontiguousarray(fl.transpose(1, 2, 0))  # (H, W, C)
    # strip column c holds the right feature at left-map column c - (d_max - 1)
    strip = np.zeros((H, C, W + D - 1), np.float32)
    s0, s1 = max(0, right_x0 + d_max - 1), min(W + D - 1, right_x0 + Wr + d_max - 1)
    if s1 > s0:
        j0 = s0 - (right_x0 + d_max - 1)
        strip[:, :, s0:s1] = fr[:, :, j0:j0 + s1 - s0].transpose(1, 0, 2)
    out = np.empty((H, W, D), np.float32)
    for x0 in range(0, W, block):
        x1 = min(W, x0 + block)
        S = np.matmul(left[:, x0:x1], strip[:, :, x0:x1 + D - 1])  # (H, bw, bw + D - 1)
        _diagonals_to_cost(S, out, x0, D, d_min, lo_x, hi_x, mode, np.float32(scale), _POW2)
    return out
