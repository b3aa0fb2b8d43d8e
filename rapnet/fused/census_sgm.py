"""Census/Hamming cost + SGM + winners fused row by row: the fast path of the census-sgm presets.

:func:`census_sgm_winners` computes each row's Hamming costs from the census codes inside
the SGM sweeps (:mod:`rapnet.fused._kernels`) and picks the winners (subpixel fit, right
view, LR check) while the row is in cache, so no cost volume is stored. It is bit-equal
to :func:`rapnet.cost.census.census_int16` followed by
:func:`rapnet.optim.sgm.sgm_winners_int16` (tests/test_fused.py). It reads census codes
(:mod:`rapnet.cost`) and runs SGM (:mod:`rapnet.optim`), so it lives apart from both;
:mod:`rapnet.fused` says when a chain takes it. ``python -m rapnet.bench.census_sgm``
times it stage by stage (figures in docs/performance.md).
"""

from __future__ import annotations

import threading

import numpy as np

from rapnet.cost.census import census_transform
from rapnet.cost.window import as_channels, parse_window
from rapnet.errors import ConfigError, ValueRangeError
from rapnet.fused._kernels import pad_ndisp, sweep_rows
from rapnet.optim.sgm import _subpixel_code, sgm_scale

__all__ = ["census_sgm_winners", "census_codes", "THREE_PATH_OVERLAP"]


def census_codes(img: np.ndarray, window: tuple[int, int]) -> np.ndarray:
    """Planar uint64 census words (H, K, W) of all channels (their Hamming distances add)."""
    chans = as_channels(img)
    codes = [census_transform(chans[:, :, c], window) for c in range(chans.shape[2])]
    return np.ascontiguousarray(np.concatenate(codes, axis=2).transpose(0, 2, 1))


THREE_PATH_OVERLAP = 32
"""Rows above its stripe over which the second thread of 3-path SGM runs its vertical
paths before it writes results (their start there is forgotten within a few rows)."""


def census_sgm_winners(
    left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, window, p1: float, p2: float,
    paths: int = 8, p2_gamma: float = 0.0, guide: np.ndarray | None = None,
    subpixel: str | None = "parabola", threads: int = 2, lr_check: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Census/Hamming cost + SGM + winners fused row by row (:mod:`rapnet.fused._kernels`).

    Equal, pixel for pixel, to :func:`rapnet.cost.census.census_int16` followed by
    :func:`rapnet.optim.sgm.sgm_winners_int16` (same scale, same rounding, same ties), without a stored
    cost volume or a separate winners pass.

    Args:
        left, right: (H, W) or (H, W, C) images; colour channels' Hamming distances add.
        window: census window (odd int or (h, w)).
        p1, p2: penalties in Hamming bits; p2_gamma and guide as :func:`rapnet.optim.sgm`.
        paths: 8 or 4 (two sweeps meeting in the middle), or 3: horizontal both ways and
            vertical from the top in one sweep (the directions of OpenCV's 3-way SGBM;
            no stored sums). With two threads 3 paths run as two stripes, the lower one
            starting its vertical paths :data:`THREE_PATH_OVERLAP` rows above its first
            row (so the result differs slightly from one thread's, where every vertical
            path starts at the top row).
        lr_check: tolerance (px) of a left-right check applied row by row (as
            :func:`rapnet.optim.refine.lr_consistency` on the results); None for none.
        threads: 2 runs the two sweeps side by side (meeting in the middle) and the two
            census transforms side by side; 1 one after the other (same result except
            for 3 paths, see above).

    Returns:
        (float32 (H, W) left disparities, NaN where none; int32 (H, W) right indices, -1).
    """
    if paths not in (3, 4, 8):
        raise ConfigError(f"fused census SGM paths must be 3, 4 or 8, got {paths!r}")
    win = parse_window(window)
    if threads > 1:  # the census kernel is nogil: the right image in a second thread
        box: list = []
        worker = threading.Thread(target=lambda: box.append(census_codes(right, win)))
        worker.start()
        try:
            cl = census_codes(left, win)
        finally:
            worker.join()
        cr = box[0] if box else census_codes(right, win)  # a failure in the worker surfaces here
    else:
        cl, cr = census_codes(left, win), census_codes(right, win)
    H, _, W = cl.shape
    channels = 1 if left.ndim == 2 else left.shape[2]
    cap = channels * (win[0] * win[1] - 1)
    scale = int(sgm_scale(cap, p2))
    if scale < 1:
        raise ValueRangeError(f"census cost {cap} + P2 {p2} exceeds the int16 range of the SGM kernels")
    rrev = np.ascontiguousarray(cr[:, :, ::-1])
    g = np.zeros((1, 1), np.float32) if guide is None or p2_gamma <= 0 else np.ascontiguousarray(guide, np.float32)
    D = int(d_max - d_min)
    Dp = pad_ndisp(D, 16 if paths == 8 else 32)  # see pad_ndisp: the L2 decides
    nd = 3 if paths == 8 else 1
    S = np.empty((H, W, Dp) if paths > 3 else (1, 1, Dp), np.int16)
    disp = np.empty((H, W), np.float32)
    right_idx = np.empty((H, W), np.int32)
    method = _subpixel_code(subpixel)
    common = (cl, rrev, g, int(d_min), D, np.int16(scale), np.int16(scale * cap),
              np.int16(round(p1 * scale)), np.int16(round(p2 * scale)), np.float32(p2_gamma), paths == 8)
    states = [(np.full((2, nd, W, Dp + 2), 16000, np.int16), np.zeros((2, nd, W), np.int16)) for _ in range(2)]
    m = H // 2
    if lr_check is not None and lr_check < 0:
        raise ValueRangeError(f"lr_check max_diff must be >= 0, got {lr_check}")
    tail = (disp, right_idx, method, np.float32(-1.0 if lr_check is None else lr_check))

    def call(forward: bool, k0: int, k1: int, mode: int, kf: int = 0, kw: int = 0, slot: int = -1) -> None:
        st = states[(0 if forward else 1) if slot < 0 else slot]
        sweep_rows(*common, forward, k0, k1, mode, kf, kw, S, st[0], st[1], *tail)

    if paths == 3:  # one sweep: horizontal both ways and vertical from the top
        ov = THREE_PATH_OVERLAP
        if threads < 2 or m < 2 * ov:
            call(True, 0, H, 2)
            return disp, right_idx
        # two stripes side by side; the lower one starts its vertical paths ov rows early
        phases = [((True, 0, m, 2, 0, 0, 0), (True, m - ov, H, 2, m - ov, m, 1))]
    else:
        phases = [((True, 0, m, 0), (False, 0, H - m, 0)), ((True, m, H, 1), (False, H - m, H, 1))]
    for a, b in phases:
        if threads > 1:
            worker = threading.Thread(target=call, args=b)
            worker.start()
            try:
                call(*a)
            finally:
                worker.join()
        else:
            call(*a)
            call(*b)
    return disp, right_idx
