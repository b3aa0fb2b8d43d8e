"""Census cost, SGM aggregation and winners fused row by row (the fast path of census-sgm).

Same recurrence, quantisation and tie rules as :mod:`rapnet.optim._sgm_kernels` (which
stays as the plain reference, and the tests compare against it bit for bit), but no cost
volume is ever stored:

* each sweep computes the Hamming costs of its current row from the census codes
  (popcount of XOR) into a row buffer that stays in cache;
* each row is then done in whole-row passes (horizontal path, vertical, the two
  diagonals), each a loop over x around a loop over d that LLVM vectorises; the
  disparity axis is padded to a multiple of 16 (``Dp``, whole AVX2 registers of int16)
  and padded lanes are held at ``BIG`` so they never win a minimum;
* 8 and 4 paths: the forward sweep (rows top to bottom) and the backward sweep (bottom
  to top) run in two threads and meet in the middle: in phase 1 each stores its path
  sums for the half of the rows it reaches first, in phase 2 each finishes the other
  half by adding the stored sums of the other sweep and picking the winners (left with
  subpixel fit, right view, left-right check) while the row is still in cache. One
  int16 (H, W, Dp) array is written once and read once; there is no winners pass;
* 3 paths (horizontal both ways, vertical from the top): one sweep, no stored sums.

The shape of these kernels follows measurements, kept so that nobody walks back into
them (figures in docs/performance.md): numba's negative-index wraparound on an offset
index (``a[r0 + i]``) stops vectorisation (slice first, index from 0); per-pixel array
views in a many-branched kernel keep their atomic reference counting (whole-row passes
instead); explicit 16-lane blocks are left scalar by LLVM (plain loops instead); uint8
paths (32 lanes) and storing the cost rows for the other sweep were no faster; one loop
over d for the three row-to-row directions of 8 paths reads the cost and the sum once;
float divisions for the adapted P2 belong in a vectorised row loop, not the pixel loop.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["pad_ndisp", "sweep_rows", "census_rows"]

_BIG = np.int16(16000)  # as _sgm_kernels: above any path cost; BIG + P1 still fits int16
LANES = 16  # int16 lanes of an AVX2 register


def pad_ndisp(D: int, lanes: int = LANES) -> int:
    """Disparity count rounded up to whole blocks of ``lanes`` (16 or 32).

    LLVM vectorises the d loops 32 int16 lanes (two AVX2 registers) per iteration and
    finishes a remainder 4 lanes at a time, which for 80 disparities (64 + 16) costs
    more than the main part; 32-lane padding (96) removes that for 3 and 4 paths, but
    slows 8 paths: their path state (2 x 3 rows of W x (Dp + 2) int16) no longer fits a
    512 KiB L2 with the rows around it (docs/performance.md). The padded lanes are
    zeroed once and never filled.
    """
    return (int(D) + lanes - 1) // lanes * lanes


@numba.njit(cache=True, inline="always")
def _popcount(v):  # pragma: no cover - compiled
    v = v - ((v >> np.uint64(1)) & np.uint64(0x5555555555555555))
    v = (v & np.uint64(0x3333333333333333)) + ((v >> np.uint64(2)) & np.uint64(0x3333333333333333))
    v = (v + (v >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (v * np.uint64(0x0101010101010101)) >> np.uint64(56)


@numba.njit(cache=True, inline="always")
def _cost_row(cl, rrev, y, d_min, D, scale, fill, out):  # pragma: no cover - compiled
    """out[x, i] = scale * sum_k popcount(cl[y, k, x] ^ cr[y, k, x - d_min - i]) for i < D;
    ``fill`` where x - d_min - i leaves the image; the padded lanes i >= D are not
    written (the caller zeroes them once).

    ``cl`` and ``rrev`` are planar uint64 words (H, K, W), the right ones with each row
    reversed (rrev[y, k, W-1-j] = cr[y, k, j]) so that the inner loops read contiguously.
    The loops run over slices indexed from 0: with an offset index (r0 + i) numba's
    negative-index wraparound keeps LLVM from vectorising. One word (census windows up
    to 65 px, grey) has a loop of its own, which is faster (docs/performance.md).
    """
    K, W = cl.shape[1], cl.shape[2]
    if K == 1:
        rr = rrev[y, 0]
        cy = cl[y, 0]
        for x in range(W):
            lo = min(max(0, x - d_min - W + 1), D)
            hi = max(min(D, x - d_min + 1), lo)
            r0 = W - 1 - (x - d_min) + lo
            n = hi - lo
            os = out[x, lo:hi]
            rs = rr[r0:r0 + n]
            a = cy[x]
            for t in range(n):
                os[t] = np.int16(_popcount(a ^ rs[t])) * scale
            if lo > 0 or hi < D:
                _cost_fill(out[x], lo, hi, D, fill)
        return
    for x in range(W):
        o = out[x]
        lo = min(max(0, x - d_min - W + 1), D)
        hi = max(min(D, x - d_min + 1), lo)
        r0 = W - 1 - (x - d_min) + lo  # rrev index of disparity index lo
        n = hi - lo
        os = o[lo:hi]
        rs = rrev[y, 0, r0:r0 + n]
        a = cl[y, 0, x]
        for t in range(n):
            os[t] = np.int16(_popcount(a ^ rs[t]))
        for k in range(1, K):
            rs = rrev[y, k, r0:r0 + n]
            a = cl[y, k, x]
            for t in range(n):
                os[t] = np.int16(os[t] + np.int16(_popcount(a ^ rs[t])))
        for t in range(n):
            os[t] = np.int16(os[t] * scale)
        _cost_fill(o, lo, hi, D, fill)


@numba.njit(cache=True, inline="always")
def _cost_fill(o, lo, hi, D, fill):  # pragma: no cover - compiled
    """Samples outside the right image; the padded lanes >= D are left as they are (0)."""
    for i in range(lo):
        o[i] = fill
    for i in range(hi, D):
        o[i] = fill


@numba.njit(cache=True, error_model="numpy")
def _p2_row(guide, y, x0, x1, yp, dx, p1, p2, gamma, out):  # pragma: no cover - compiled
    """out[x] = P2 adapted to |I(y, x) - I(yp, x - dx)| for x in [x0, x1) (as _sgm_kernels._p2).

    A loop of its own (vectorised divisions; "numpy" error model, no zero checks): inside
    the per-pixel loop the two float divisions cost more than the horizontal path step.
    """
    if gamma <= 0:
        for x in range(x0, x1):
            out[x] = p2
        return
    fp1, fp2 = np.float32(p1), np.float32(p2)
    for x in range(x0, x1):
        g = abs(guide[y, x] - guide[yp, x - dx])
        out[x] = np.int16(max(fp1, fp2 / (np.float32(1.0) + g / gamma)) + np.float32(0.5))


@numba.njit(cache=True, nogil=True)
def census_rows(cl, rrev, d_min, D, scale, fill, y0, y1, out):  # pragma: no cover - compiled
    """Cost rows y0..y1-1 into out (int16 (H, W, Dp), padded lanes zeroed by the caller);
    for tests and timing."""
    for y in range(y0, y1):
        _cost_row(cl, rrev, y, d_min, D, scale, fill, out[y])


@numba.njit(cache=True, inline="always")
def _row_pass(C, old, omin, cur, cmin, acc, p2row, p1, padlo, shift, fresh, add):  # pragma: no cover
    """One row-to-row direction for a whole row: cur[x] from old[x - shift] (row buffers
    (W, Dp + 2) with BIG at both ends), its minimum into cmin[x], summed into acc[x].

    Columns whose predecessor x - shift is outside the row, or every column when
    ``fresh`` (first row of the sweep), start the path (cur = C). Whole rows of 2-D arrays
    by index, so no array view is made per pixel (see :func:`sweep_rows`).
    """
    W, Dp = C.shape
    x0 = max(0, shift)
    x1 = min(W, W + shift)
    for x in range(W):
        if fresh or x < x0 or x >= x1:
            m = _BIG
            for d in range(Dp):
                v = C[x, d]
                f = padlo[d]
                v = v if v > f else f
                cur[x, d + 1] = v
                acc[x, d] = np.int16(acc[x, d] + v) if add else v
                m = v if v < m else m
            cmin[x] = m
            continue
        xs = x - shift
        mprev = omin[xs]
        jump = np.int16(mprev + p2row[x])
        m = _BIG
        for d in range(Dp):
            a = old[xs, d + 1]
            e = old[xs, d]
            f = old[xs, d + 2]
            e = e if e < f else f
            e = np.int16(e + p1)
            a = a if a < jump else jump
            a = a if a < e else e
            v = np.int16(C[x, d] + a - mprev)
            f = padlo[d]
            v = v if v > f else f
            cur[x, d + 1] = v
            acc[x, d] = np.int16(acc[x, d] + v) if add else v
            m = v if v < m else m
        cmin[x] = m


@numba.njit(cache=True, inline="always")
def _row_pass3(C, old, omin, cur, cmin, acc, p2r, p1, padlo, s, fresh):  # pragma: no cover
    """The three row-to-row directions of the 8-path sweep (vertical, diagonal from x - s,
    diagonal from x + s) in one loop over d for the columns where all three have a
    predecessor: C[x] is read and acc[x] updated once for the three (a pass per direction
    moved 2.3 times the bytes through the L2, which bounded it). Edge columns and the
    first row go through :func:`_row_pass` per direction. old/cur (3, W, Dp + 2),
    omin/cmin (3, W), p2r rows 1..3 as in :func:`sweep_rows`.
    """
    W, Dp = C.shape
    if fresh or W < 3:
        for r in range(3):
            shift = 0 if r == 0 else (s if r == 1 else -s)
            _row_pass(C, old[r], omin[r], cur[r], cmin[r], acc, p2r[r + 1], p1, padlo, shift, fresh, True)
        return
    for x in (0, W - 1):  # one diagonal starts here: each direction on its own
        for r in range(3):
            shift = 0 if r == 0 else (s if r == 1 else -s)
            _pass_column(C, old[r], omin[r], cur[r], cmin[r], acc, p2r[r + 1], p1, padlo, shift, x)
    for x in range(1, W - 1):
        xa, xb = x - s, x + s
        mv, ma, mb = omin[0, x], omin[1, xa], omin[2, xb]
        jv = np.int16(mv + p2r[1, x])
        ja = np.int16(ma + p2r[2, x])
        jb = np.int16(mb + p2r[3, x])
        nv, na, nb = _BIG, _BIG, _BIG
        for d in range(Dp):
            c = C[x, d]
            f = padlo[d]
            a = old[0, x, d + 1]
            e = old[0, x, d]
            g = old[0, x, d + 2]
            e = e if e < g else g
            e = np.int16(e + p1)
            a = a if a < jv else jv
            a = a if a < e else e
            v0 = np.int16(c + a - mv)
            v0 = v0 if v0 > f else f
            a = old[1, xa, d + 1]
            e = old[1, xa, d]
            g = old[1, xa, d + 2]
            e = e if e < g else g
            e = np.int16(e + p1)
            a = a if a < ja else ja
            a = a if a < e else e
            v1 = np.int16(c + a - ma)
            v1 = v1 if v1 > f else f
            a = old[2, xb, d + 1]
            e = old[2, xb, d]
            g = old[2, xb, d + 2]
            e = e if e < g else g
            e = np.int16(e + p1)
            a = a if a < jb else jb
            a = a if a < e else e
            v2 = np.int16(c + a - mb)
            v2 = v2 if v2 > f else f
            cur[0, x, d + 1] = v0
            cur[1, x, d + 1] = v1
            cur[2, x, d + 1] = v2
            acc[x, d] = np.int16(acc[x, d] + v0 + v1 + v2)
            nv = v0 if v0 < nv else nv
            na = v1 if v1 < na else na
            nb = v2 if v2 < nb else nb
        cmin[0, x] = nv
        cmin[1, x] = na
        cmin[2, x] = nb


@numba.njit(cache=True, inline="always")
def _pass_column(C, old, omin, cur, cmin, acc, p2row, p1, padlo, shift, x):  # pragma: no cover
    """One column of :func:`_row_pass` (start where the predecessor is outside)."""
    W, Dp = C.shape
    xs = x - shift
    if xs < 0 or xs >= W:
        m = _BIG
        for d in range(Dp):
            v = C[x, d]
            f = padlo[d]
            v = v if v > f else f
            cur[x, d + 1] = v
            acc[x, d] = np.int16(acc[x, d] + v)
            m = v if v < m else m
        cmin[x] = m
        return
    mprev = omin[xs]
    jump = np.int16(mprev + p2row[x])
    m = _BIG
    for d in range(Dp):
        a = old[xs, d + 1]
        e = old[xs, d]
        f = old[xs, d + 2]
        e = e if e < f else f
        e = np.int16(e + p1)
        a = a if a < jump else jump
        a = a if a < e else e
        v = np.int16(C[x, d] + a - mprev)
        f = padlo[d]
        v = v if v > f else f
        cur[x, d + 1] = v
        acc[x, d] = np.int16(acc[x, d] + v)
        m = v if v < m else m
    cmin[x] = m


@numba.njit(cache=True, inline="always")
def _row_horizontal(C, hrow, acc, p2row, p1, padlo, s, add):  # pragma: no cover
    """The horizontal path of one row, from x - s (s = 1: left to right), in hrow (W, Dp + 2)."""
    W, Dp = C.shape
    m = _BIG
    for j in range(W):
        x = j if s > 0 else W - 1 - j
        if j == 0:
            nm = _BIG
            for d in range(Dp):
                v = C[x, d]
                f = padlo[d]
                v = v if v > f else f
                hrow[x, d + 1] = v
                acc[x, d] = np.int16(acc[x, d] + v) if add else v
                nm = v if v < nm else nm
            m = nm
            continue
        xs = x - s
        jump = np.int16(m + p2row[x])
        nm = _BIG
        for d in range(Dp):
            a = hrow[xs, d + 1]
            e = hrow[xs, d]
            f = hrow[xs, d + 2]
            e = e if e < f else f
            e = np.int16(e + p1)
            a = a if a < jump else jump
            a = a if a < e else e
            v = np.int16(C[x, d] + a - m)
            f = padlo[d]
            v = v if v > f else f
            hrow[x, d + 1] = v
            acc[x, d] = np.int16(acc[x, d] + v) if add else v
            nm = v if v < nm else nm
        m = nm


@numba.njit(cache=True, nogil=True)
def sweep_rows(cl, rrev, guide, d_min, D, scale, fill, p1, p2, gamma, eight, forward,
               k0, k1, mode, kf, kw, S, prev, pmin, disp, right, method, lr):  # pragma: no cover
    """Sweep steps k0..k1-1 of one direction set (forward: rows top to bottom).

    Each row is done in whole-row passes (costs, horizontal path, vertical path, the two
    diagonals), every pass a loop over x around a vectorised loop over d that addresses
    rows of 2-D arrays by index. An earlier per-pixel form made array views per pixel,
    whose reference counting numba did not prune in this kernel: an empty pixel loop
    with three views cost more than a path (docs/performance.md).

    Args:
        cl, rrev: census codes as planar uint64 words (H, K, W), the right ones with
            each row reversed (see :func:`_cost_row`).
        mode: 0 (phase 1) writes each row's path sum to S; 1 (phase 2) reads the other
            sweep's sum from S and picks the winners of the total; 2 (3 paths in one
            sweep, eight False) adds the horizontal path from x + s and picks the
            winners without S.
        kf: the step at which the row-to-row paths start (0, or the first row of a
            stripe); kw: the first step whose winners are written (rows before it only
            run the paths).
        S: int16 (H, W, Dp) path sums of the rows of phase 1 (unused in mode 2).
        prev, pmin: path state of the row-to-row directions, int16 (2, nd, W, Dp + 2)
            and (2, nd, W), kept between calls (step k writes slot k & 1); filled with
            BIG at the start (the ends of each row of prev must stay BIG).
        disp, right: float32 and int32 (H, W) outputs written in modes 1 and 2.
        method: subpixel fit, 0 none, 1 parabola, 2 equiangular.
        lr: left-right check tolerance in px (float32), < 0 for none.
    """
    H, W = cl.shape[0], cl.shape[2]
    Dp = S.shape[2]
    s = 1 if forward else -1
    padlo = np.full(Dp, np.int16(-32768), np.int16)
    padlo[D:] = _BIG
    crow = np.zeros((W, Dp), np.int16)  # padded lanes stay 0
    hrow = np.full((W, Dp + 2), _BIG, np.int16)
    finish = mode > 0
    tot = np.empty((W, Dp), np.int16)
    p2r = np.empty((4, W), np.int16)
    rb = np.empty(W, np.int32)
    for k in range(k0, k1):
        y = k if forward else H - 1 - k
        yp = y - s
        _cost_row(cl, rrev, y, d_min, D, scale, fill, crow)
        _p2_row(guide, y, max(0, s), min(W, W + s), y, s, p1, p2, gamma, p2r[0])
        if k > kf:
            _p2_row(guide, y, 0, W, yp, 0, p1, p2, gamma, p2r[1])
            if eight:
                _p2_row(guide, y, max(0, s), min(W, W + s), yp, s, p1, p2, gamma, p2r[2])
                _p2_row(guide, y, max(0, -s), min(W, W - s), yp, -s, p1, p2, gamma, p2r[3])
        acc = tot if finish else S[y]
        _row_horizontal(crow, hrow, acc, p2r[0], p1, padlo, s, False)
        if mode == 2:  # the opposite horizontal direction, in the same sweep
            _p2_row(guide, y, max(0, -s), min(W, W - s), y, -s, p1, p2, gamma, p2r[2])
            _row_horizontal(crow, hrow, acc, p2r[2], p1, padlo, -s, True)
        cur, old = prev[k & 1], prev[1 - (k & 1)]
        cmin, omin = pmin[k & 1], pmin[1 - (k & 1)]
        if eight:
            _row_pass3(crow, old, omin, cur, cmin, acc, p2r, p1, padlo, s, k == kf)
        else:
            _row_pass(crow, old[0], omin[0], cur[0], cmin[0], acc, p2r[1], p1, padlo, 0, k == kf, True)
        if mode == 1:
            o = S[y]
            for x in range(W):
                for d in range(Dp):
                    tot[x, d] = np.int16(tot[x, d] + o[x, d])
        if finish and k >= kw:
            _row_winners(tot, D, d_min, method, disp[y], right[y], rb, lr)


@numba.njit(cache=True, inline="always")
def _row_winners(tot, D, d_min, method, disp, right, rb, lr):  # pragma: no cover - compiled
    """Left WTA with subpixel fit and right-view WTA of one row of total costs (int16 (W, Dp)).

    Same rules as :func:`rapnet.optim._sgm_kernels.winners_q`: only disparities whose
    right pixel is inside compete, ties go to the smallest disparity. Each sample is
    packed as ``cost << 16 | index`` (costs are >= 0), so one vectorised int32 minimum
    gives the winner and its first index; the right view keeps its running minima in
    ``rb`` (int32 (W,) scratch) in reversed order (slot W - 1 - x_r), which the inner
    loop then reads contiguously. ``lr`` >= 0 applies the left-right check with that
    tolerance (px, float32) to the row once its right view is complete.
    """
    W = tot.shape[0]
    none = np.int32(2147483647)
    for j in range(W):
        rb[j] = none
    for x in range(W):
        lo = max(0, x - d_min - W + 1)
        hi = min(D, x - d_min + 1)
        if hi <= lo:
            disp[x] = np.nan
            continue
        r0 = W - 1 - (x - d_min) + lo
        n = hi - lo
        av = tot[x, lo:hi]
        rv = rb[r0:r0 + n]  # slices indexed from 0: no wraparound checks, so it vectorises
        m = none
        for t in range(n):
            v = (np.int32(av[t]) << 16) | (t + lo)
            m = v if v < m else m
            r = rv[t]
            rv[t] = v if v < r else r
        bi = m & 0xFFFF
        off = np.float32(0.0)
        if method > 0 and bi - 1 >= lo and bi + 1 < hi:
            cm = np.float32(tot[x, bi - 1])
            c0 = np.float32(m >> 16)
            cp = np.float32(tot[x, bi + 1])
            den = 2.0 * max(cm - c0, cp - c0) if method == 2 else 2.0 * (cm - 2.0 * c0 + cp)
            if den > 0:
                off = min(max((cm - cp) / den, -0.5), 0.5)
        disp[x] = np.float32(d_min + bi) + off
    for j in range(W):
        v = rb[W - 1 - j]
        right[j] = (v & 0xFFFF) if v != none else -1
    if lr >= 0:  # left-right check, as rapnet.optim.refine.lr_consistency
        for x in range(W):
            d = disp[x]
            if not np.isfinite(d):
                continue
            xr = np.rint(np.float64(x) - np.float64(d))
            ok = False
            if 0 <= xr < W:
                ri = right[int(xr)]
                ok = ri >= 0 and abs(d - (np.float32(ri) + np.float32(d_min))) <= lr
            if not ok:
                disp[x] = np.nan
