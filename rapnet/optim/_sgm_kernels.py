"""numba kernels of semi-global matching: two sweeps, each computing half of the paths.

Path costs of a direction r = (dy, dx):

    L_r(p, d) = C(p, d) + min(L_r(p-r, d), L_r(p-r, d+-1) + P1, min_k L_r(p-r, k) + P2(p))
                - min_k L_r(p-r, k)

The sweeps run on int16 costs (16 AVX2 lanes; faster than a float32 form):
:func:`quantise` maps a float volume to int16 with ``q = round(min(C, cap) * scale)``,
+inf counting as ``cap`` (the largest finite cost), and the penalties are scaled alike.
``scale`` is chosen by the caller so that 8 * (cap + P2) * scale stays below 32767, so no
path sum can overflow (L_r <= C + P2). ``guide`` is a grey image for the gradient-adapted
P2 = max(P1, P2 / (1 + |I(p) - I(p-r)| / gamma)); gamma <= 0 keeps P2 constant. The
per-disparity loops are branch-free (ternary minima, the reduction in its own loop) over
buffers padded with a large value at both ends, so that LLVM vectorises them.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["sgm_pass", "finite_max", "quantise", "combine", "winners_q", "winners_masked", "Q_BOUND"]

_BIG = np.int16(16000)  # padding: above any path cost, and + P1 still fits int16
Q_BOUND = 4000  # the caller keeps (cap + P2) * scale <= Q_BOUND: 8 paths sum to < 32767


@numba.njit(cache=True, inline="always")
def _p2(guide, y, x, yp, xp, p1, p2, gamma):  # pragma: no cover - compiled
    if gamma <= 0:
        return p2
    g = abs(guide[y, x] - guide[yp, xp])
    return np.int16(max(np.float32(p1), np.float32(p2) / (np.float32(1.0) + g / gamma)) + np.float32(0.5))


@numba.njit(cache=True, inline="always")
def _min_of(cur, D):  # pragma: no cover - compiled
    m = _BIG
    for d in range(D):
        v = cur[d + 1]
        m = v if v < m else m
    return m


@numba.njit(cache=True, inline="always")
def _start(c, cur):  # pragma: no cover - compiled
    D = c.shape[0]
    for d in range(D):
        cur[d + 1] = c[d]
    return _min_of(cur, D)


@numba.njit(cache=True, inline="always")
def _step(c, prev, cur, p1, p2, mprev):  # pragma: no cover - compiled
    """cur[1:D+1] = c + min(prev[d], prev[d+-1] + p1, mprev + p2) - mprev; returns min(cur)."""
    D = c.shape[0]
    jump = np.int16(mprev + p2)
    for d in range(D):
        a = prev[d + 1]
        b = prev[d]
        e = prev[d + 2]
        b = b if b < e else e
        b = np.int16(b + p1)
        a = a if a < jump else jump
        a = a if a < b else b
        cur[d + 1] = np.int16(c[d] + a - mprev)
    return _min_of(cur, D)


@numba.njit(cache=True, nogil=True)
def sgm_pass(C, S, guide, forward, eight, p1, p2, gamma):  # pragma: no cover - compiled
    """One sweep over an int16 volume computing 2 (4-path mode) or 4 (8-path mode) directions.

    forward=True visits rows top to bottom and pixels left to right and computes the
    directions (0, 1), (1, 0) and, with ``eight``, (1, 1), (1, -1); forward=False the
    opposite four. ``S`` (int16, like C) receives the sum of those paths (written, not
    added). Single-threaded and nogil: the two sweeps run in two threads.
    """
    H, W, D = C.shape
    s = 1 if forward else -1
    nd = 3 if eight else 1  # row-to-row directions: vertical (+ two diagonals)
    prev = np.full((nd, W + 2, D + 2), _BIG, np.int16)
    cur = np.full((nd, W + 2, D + 2), _BIG, np.int16)
    pmin = np.zeros((nd, W + 2), np.int16)
    cmin = np.zeros((nd, W + 2), np.int16)
    hb = np.full((2, D + 2), _BIG, np.int16)
    for k in range(H):
        y = k if forward else H - 1 - k
        yp = y - s
        hm = _BIG
        for j in range(W):
            x = j if forward else W - 1 - j
            c = C[y, x]
            a = hb[j & 1]  # horizontal path, from x - s in the same row
            b = hb[1 - (j & 1)]
            if j == 0:
                hm = _start(c, a)
            else:
                hm = _step(c, b, a, p1, _p2(guide, y, x, y, x - s, p1, p2, gamma), hm)
            out_s = S[y, x]
            for d in range(D):
                out_s[d] = a[d + 1]
            for r in range(nd):  # vertical, then the diagonals from x - s and x + s
                xs = x if r == 0 else (x - s if r == 1 else x + s)
                out = cur[r, x + 1]
                if k == 0 or xs < 0 or xs >= W:
                    cmin[r, x + 1] = _start(c, out)
                else:
                    pp2 = _p2(guide, y, x, yp, xs, p1, p2, gamma)
                    cmin[r, x + 1] = _step(c, prev[r, xs + 1], out, p1, pp2, pmin[r, xs + 1])
                for d in range(D):
                    out_s[d] = np.int16(out_s[d] + out[d + 1])
        prev, cur = cur, prev
        pmin, cmin = cmin, pmin


@numba.njit(cache=True)
def _row_finite_max(row):  # pragma: no cover - compiled
    """max(0, largest finite value) of a (W, D) row; branch-free, so it vectorises."""
    m = np.float32(0)
    for x in range(row.shape[0]):
        c = row[x]
        for d in range(row.shape[1]):
            w = c[d] if c[d] < np.inf else np.float32(0)
            m = w if w > m else m
    return m


@numba.njit(cache=True, parallel=True)
def finite_max(C):  # pragma: no cover - compiled
    """Largest finite value of C (0 if none), one parallel pass."""
    H = C.shape[0]
    rows = np.zeros(H, np.float32)
    for y in numba.prange(H):
        rows[y] = _row_finite_max(C[y])
    return rows.max()


@numba.njit(cache=True, parallel=True)
def quantise(C, cap, scale):  # pragma: no cover - compiled
    """int16 round(min(C, cap) * scale); +inf counts as cap."""
    H, W, D = C.shape
    out = np.empty((H, W, D), np.int16)
    for y in numba.prange(H):
        for x in range(W):
            for d in range(D):
                v = C[y, x, d]
                v = v if v < cap else cap
                out[y, x, d] = np.int16(v * scale + np.float32(0.5))
    return out


@numba.njit(cache=True, parallel=True)
def combine(C, A, B, scale):  # pragma: no cover - compiled
    """float32 (A + B) / scale, +inf where C is +inf."""
    H, W, D = C.shape
    out = np.empty((H, W, D), np.float32)
    inv = np.float32(1.0) / scale
    for y in numba.prange(H):
        for x in range(W):
            for d in range(D):
                v = np.float32(np.int32(A[y, x, d]) + np.int32(B[y, x, d])) * inv
                out[y, x, d] = np.inf if C[y, x, d] == np.inf else v
    return out


@numba.njit(cache=True, parallel=True)
def winners_q(A, B, d_min, method, scale):  # pragma: no cover - compiled
    """WTA of S = A + B (int16 sweep sums) with subpixel fit, and the right-view WTA.

    Only disparities whose right pixel lies inside the image compete (the +inf samples of
    the float path). method: 0 none, 1 parabola, 2 equiangular.

    Returns:
        (float32 (H, W) left disparities, NaN where none; int32 (H, W) right indices, -1).
    """
    H, W, D = A.shape
    disp = np.empty((H, W), np.float32)
    right = np.empty((H, W), np.int32)
    big = np.int32(2147483647)
    for y in numba.prange(H):
        rbest = np.full(W, big, np.int32)
        ridx = np.full(W, -1, np.int32)
        for x in range(W):
            lo = max(0, x - d_min - W + 1)
            hi = min(D, x - d_min + 1)
            if hi <= lo:
                disp[y, x] = np.nan
                continue
            a = A[y, x]
            b = B[y, x]
            m = big
            if lo == 0 and hi == D:  # interior pixel: fixed bounds vectorise
                for i in range(D):
                    v = np.int32(a[i]) + np.int32(b[i])
                    m = v if v < m else m
            else:
                for i in range(lo, hi):
                    v = np.int32(a[i]) + np.int32(b[i])
                    m = v if v < m else m
            bi = lo
            for i in range(lo, hi):  # first index holding the minimum (ties: smallest d)
                if np.int32(a[i]) + np.int32(b[i]) == m:
                    bi = i
                    break
            off = np.float32(0.0)
            if method > 0 and bi - 1 >= lo and bi + 1 < hi:
                cm = np.float32(np.int32(a[bi - 1]) + np.int32(b[bi - 1]))
                c0 = np.float32(m)
                cp = np.float32(np.int32(a[bi + 1]) + np.int32(b[bi + 1]))
                den = 2.0 * max(cm - c0, cp - c0) if method == 2 else 2.0 * (cm - 2.0 * c0 + cp)
                if den > 0:
                    off = min(max((cm - cp) / den, -0.5), 0.5)
            disp[y, x] = np.float32(d_min + bi) + off
            # right view: right pixel j = x - d_min - i sees this sample; branch-free so
            # it vectorises; strict < keeps the first (smallest i) minimum, as np.argmin
            base = x - d_min
            for i in range(lo, hi):
                j = base - i
                v = np.int32(a[i]) + np.int32(b[i])
                r = rbest[j]
                better = v < r
                rbest[j] = v if better else r
                ridx[j] = i if better else ridx[j]
        right[y] = ridx
    return disp, right


@numba.njit(cache=True, parallel=True)
def winners_masked(C, A, B, d_min, method, want_right, right_lo=0, col_lo=None, col_hi=None):  # pragma: no cover
    """WTA of S = A + B where C is finite, subpixel fit, and the right-view WTA.

    The int16 twin of ``wta.winners`` + ``refine.subpixel`` on the float volume that
    :func:`combine` would build: the same winners and ties (the first minimum; the sums
    are integers, so their order is the float volume's), +inf samples of C left out, and
    subpixel offsets through the finite neighbours only. method: 0 none, 1 parabola,
    2 equiangular.

    ``right_lo`` <= 0: the right view covers columns [right_lo, W) of the volume's grid
    (a region's right pixels left of its first column; their candidates inside it).
    ``col_lo``, ``col_hi`` (W,): when given, the finite samples of column x are
    [col_lo[x], col_hi[x]) in every row (the column rule) and C is not read.

    Returns:
        (float32 (H, W) left disparities, NaN where none; int32 (H, W - right_lo) right
        indices (column j is right pixel j + right_lo), -1 where none, or (1, 1) when
        not ``want_right``).
    """
    H, W, D = A.shape
    disp = np.empty((H, W), np.float32)
    right = np.full((H, W - right_lo) if want_right else (1, 1), -1, np.int32)
    big = np.int32(2147483647)
    for y in numba.prange(H):
        s = np.empty((W, D), np.int32)
        for x in range(W):
            a, b, sx = A[y, x], B[y, x], s[x]
            if col_lo is None:
                c = C[y, x]
                for i in range(D):
                    sx[i] = (np.int32(a[i]) + np.int32(b[i])) if c[i] < np.inf else big
            else:
                for i in range(D):
                    sx[i] = np.int32(a[i]) + np.int32(b[i])
                for i in range(col_lo[x]):
                    sx[i] = big
                for i in range(col_hi[x], D):
                    sx[i] = big
            m = big
            for i in range(D):
                v = sx[i]
                m = v if v < m else m
            if m == big:
                disp[y, x] = np.nan
                continue
            bi = D
            for i in range(D):  # the first index holding the minimum, as a vectorised min
                k = i if sx[i] == m else D
                bi = k if k < bi else bi
            off = np.float32(0.0)
            if method > 0 and 0 < bi < D - 1 and sx[bi - 1] < big and sx[bi + 1] < big:
                cm, c0, cp = np.float32(sx[bi - 1]), np.float32(m), np.float32(sx[bi + 1])
                den = 2.0 * max(cm - c0, cp - c0) if method == 2 else 2.0 * (cm - 2.0 * c0 + cp)
                if den > 0:
                    off = min(max((cm - cp) / den, -0.5), 0.5)
            disp[y, x] = np.float32(d_min + bi) + off
        if want_right:
            for xr in range(right_lo, W):
                lo = max(0, -d_min - xr)
                hi = min(D, W - d_min - xr)
                m = big
                bi = -1
                for i in range(lo, hi):
                    v = s[xr + d_min + i, i]
                    better = v < m
                    m = v if better else m
                    bi = i if better else bi
                right[y, xr - right_lo] = bi
    return disp, right
