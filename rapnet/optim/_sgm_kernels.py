"""numba kernels of semi-global matching (one path direction per call).

Each kernel adds the path costs L_r of one direction r = (dy, dx) into ``S``:

    L_r(p, d) = C(p, d) + min(L_r(p-r, d), L_r(p-r, d+-1) + P1, min_k L_r(p-r, k) + P2(p))
                - min_k L_r(p-r, k)

``C`` must be finite (the caller replaces +inf). ``guide`` is a grey image used for the
gradient-adapted P2 = max(P1, P2 / (1 + |I(p) - I(p-r)| / gamma)); gamma <= 0 keeps P2.
The per-disparity loops are branch-free over a buffer padded with a large value at both
ends so that LLVM vectorises them.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["sgm_horizontal", "sgm_sweep"]

_BIG = np.float32(1e30)


@numba.njit(cache=True, fastmath=True, inline="always")
def _step(c, prev, cur, p1, p2, mprev):  # pragma: no cover - compiled
    """cur[1:D+1] = c + min(prev[d], prev[d+-1] + p1, mprev + p2) - mprev; returns min(cur)."""
    D = c.shape[0]
    jump = mprev + p2
    m = _BIG
    for d in range(D):
        v = min(min(prev[d + 1], jump), min(prev[d], prev[d + 2]) + p1)
        v = c[d] + v - mprev
        cur[d + 1] = v
        m = min(m, v)
    return m


@numba.njit(cache=True, fastmath=True, inline="always")
def _p2(guide, y, x, yp, xp, p1, p2, gamma):  # pragma: no cover - compiled
    if gamma <= 0:
        return p2
    g = abs(guide[y, x] - guide[yp, xp])
    return max(p1, p2 / (np.float32(1.0) + g / gamma))


@numba.njit(cache=True, fastmath=True, parallel=True)
def sgm_horizontal(C, S, guide, dx, p1, p2, gamma):  # pragma: no cover - compiled
    """Add the path along rows (dx = +1: left to right, -1: right to left) into S."""
    H, W, D = C.shape
    for y in numba.prange(H):
        a = np.full(D + 2, _BIG, np.float32)
        b = np.full(D + 2, _BIG, np.float32)
        x = 0 if dx > 0 else W - 1
        m = _BIG
        for d in range(D):
            a[d + 1] = C[y, x, d]
            S[y, x, d] += C[y, x, d]
            m = min(m, C[y, x, d])
        for k in range(1, W):
            x = k if dx > 0 else W - 1 - k
            pp2 = _p2(guide, y, x, y, x - dx, p1, p2, gamma)
            m = _step(C[y, x], a, b, p1, pp2, m)
            for d in range(D):
                S[y, x, d] += b[d + 1]
            a, b = b, a


@numba.njit(cache=True, fastmath=True, parallel=True)
def _sweep_row(C, S, guide, y, yp, dx, prev, prevmin, cur, curmin, p1, p2, gamma):  # pragma: no cover
    H, W, D = C.shape
    for x in numba.prange(W):
        xp = x - dx
        if yp < 0 or xp < 0 or xp >= W:
            m = _BIG
            for d in range(D):
                cur[x, d + 1] = C[y, x, d]
                m = min(m, C[y, x, d])
            curmin[x] = m
        else:
            pp2 = _p2(guide, y, x, yp, xp, p1, p2, gamma)
            curmin[x] = _step(C[y, x], prev[xp], cur[x], p1, pp2, prevmin[xp])
        for d in range(D):
            S[y, x, d] += cur[x, d + 1]


@numba.njit(cache=True)
def sgm_sweep(C, S, guide, dy, dx, p1, p2, gamma):  # pragma: no cover - compiled
    """Add a path with a vertical component (dy = +-1, dx in {-1, 0, 1}) into S, row by row."""
    H, W, D = C.shape
    prev = np.full((W, D + 2), _BIG, np.float32)
    cur = np.full((W, D + 2), _BIG, np.float32)
    prevmin = np.zeros(W, np.float32)
    curmin = np.zeros(W, np.float32)
    for k in range(H):
        y = k if dy > 0 else H - 1 - k
        yp = y - dy if k > 0 else -1
        _sweep_row(C, S, guide, y, yp, dx, prev, prevmin, cur, curmin, p1, p2, gamma)
        prev, cur = cur, prev
        prevmin, curmin = curmin, prevmin
