"""numba kernels of semi-global matching: two sweeps, each computing half of the paths.

Path costs of a direction r = (dy, dx):

    L_r(p, d) = C(p, d) + min(L_r(p-r, d), L_r(p-r, d+-1) + P1, min_k L_r(p-r, k) + P2(p))
                - min_k L_r(p-r, k)

+inf costs count as ``cap`` (the largest finite cost). ``guide`` is a grey image used for the
gradient-adapted P2 = max(P1, P2 / (1 + |I(p) - I(p-r)| / gamma)); gamma <= 0 keeps P2.
The per-disparity loops are branch-free over a buffer padded with a large value at both
ends so that LLVM vectorises them.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["sgm_pass", "finite_max", "combine"]

_BIG = np.float32(1e30)
# no "ninf": inputs may hold +inf (clamped with min(c, cap)); NaN never occurs
_FM = {"nnan", "nsz", "reassoc", "contract", "arcp"}


@numba.njit(cache=True, fastmath=_FM, inline="always")
def _p2(guide, y, x, yp, xp, p1, p2, gamma):  # pragma: no cover - compiled
    if gamma <= 0:
        return p2
    g = abs(guide[y, x] - guide[yp, xp])
    return max(p1, p2 / (np.float32(1.0) + g / gamma))


@numba.njit(cache=True, fastmath=_FM, inline="always")
def _start(c, cap, cur):  # pragma: no cover - compiled
    m = _BIG
    for d in range(c.shape[0]):
        v = min(c[d], cap)
        cur[d + 1] = v
        m = min(m, v)
    return m


@numba.njit(cache=True, fastmath=_FM, inline="always")
def _step_cap(c, cap, prev, cur, p1, p2, mprev):  # pragma: no cover - compiled
    D = c.shape[0]
    jump = mprev + p2
    m = _BIG
    for d in range(D):
        v = min(min(prev[d + 1], jump), min(prev[d], prev[d + 2]) + p1)
        v = min(c[d], cap) + v - mprev
        cur[d + 1] = v
        m = min(m, v)
    return m


@numba.njit(cache=True, fastmath=_FM, nogil=True)
def sgm_pass(C, S, guide, forward, eight, cap, p1, p2, gamma):  # pragma: no cover - compiled
    """One sweep over the image computing 2 (4-path mode) or 4 (8-path mode) directions at once.

    forward=True visits rows top to bottom and pixels left to right and computes the
    directions (0, 1), (1, 0) and, with ``eight``, (1, 1), (1, -1); forward=False the
    opposite four. ``S`` receives the sum of those paths (written, not added). Costs
    above ``cap`` (the +inf samples) count as ``cap``. Single-threaded and nogil: the
    two sweeps run in two threads.
    """
    H, W, D = C.shape
    s = 1 if forward else -1
    nd = 3 if eight else 1  # row-to-row directions: vertical (+ two diagonals)
    prev = np.full((nd, W + 2, D + 2), _BIG, np.float32)
    cur = np.full((nd, W + 2, D + 2), _BIG, np.float32)
    pmin = np.zeros((nd, W + 2), np.float32)
    cmin = np.zeros((nd, W + 2), np.float32)
    hb = np.full((2, D + 2), _BIG, np.float32)
    for k in range(H):
        y = k if forward else H - 1 - k
        yp = y - s
        hm = _BIG
        for j in range(W):
            x = j if forward else W - 1 - j
            c = C[y, x]
            # horizontal path (from x - s in the same row)
            a = hb[j & 1]
            b = hb[1 - (j & 1)]
            if j == 0:
                hm = _start(c, cap, a)
            else:
                pp2 = _p2(guide, y, x, y, x - s, p1, p2, gamma)
                hm = _step_cap(c, cap, b, a, p1, pp2, hm)
            for d in range(D):
                S[y, x, d] = a[d + 1]
            # row-to-row paths: vertical, then diagonals from x - s and x + s
            for r in range(nd):
                xs = x if r == 0 else (x - s if r == 1 else x + s)
                out = cur[r, x + 1]
                if k == 0 or xs < 0 or xs >= W:
                    cmin[r, x + 1] = _start(c, cap, out)
                else:
                    pp2 = _p2(guide, y, x, yp, xs, p1, p2, gamma)
                    cmin[r, x + 1] = _step_cap(c, cap, prev[r, xs + 1], out, p1, pp2, pmin[r, xs + 1])
                for d in range(D):
                    S[y, x, d] += out[d + 1]
        prev, cur = cur, prev
        pmin, cmin = cmin, pmin


@numba.njit(cache=True, parallel=True)
def finite_max(C):  # pragma: no cover - compiled
    """Largest finite value of C (0 if none), one parallel pass."""
    H = C.shape[0]
    rows = np.zeros(H, np.float32)
    for y in numba.prange(H):
        m = np.float32(0)
        for x in range(C.shape[1]):
            for d in range(C.shape[2]):
                v = C[y, x, d]
                if v < np.inf and v > m:
                    m = v
        rows[y] = m
    return rows.max()


@numba.njit(cache=True, parallel=True, fastmath=False)
def combine(C, A, B):  # pragma: no cover - compiled
    """A += B in place, +inf where C is +inf."""
    H, W, D = C.shape
    for y in numba.prange(H):
        for x in range(W):
            for d in range(D):
                v = A[y, x, d] + B[y, x, d]
                A[y, x, d] = np.inf if C[y, x, d] == np.inf else v
