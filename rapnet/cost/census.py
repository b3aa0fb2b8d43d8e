"""Census transform and Hamming cost (Zabih & Woodfill 1994).

Each pixel gets a bit string: one bit per neighbour in a (h, w) window, set where the
neighbour is darker than the centre (edges replicated). The cost of disparity d is the
Hamming distance between the strings of the left pixel and of the right pixel x - d,
optionally summed over an aggregation window. Robust to gain and offset changes
between the views. Colour images: one census per channel, Hamming distances summed.

Kernels are numba-compiled (parallel over rows), O(H*W*D*words) with
``words = ceil((h*w - 1) / 64)``; the transform is O(H*W*h*w) once per image.
"""

from __future__ import annotations

import numba
import numpy as np

from rapnet.cost.window import as_channels, box_sum, parse_window
from rapnet.types import CostVolume

__all__ = ["census_transform", "census", "hamming_volume", "census_int16"]


@numba.njit(cache=True, nogil=True)
def _census_kernel(padded: np.ndarray, wh: int, ww: int) -> np.ndarray:  # pragma: no cover - compiled
    """Census of the interior of an edge-padded image; offsets outside, pixels inside.

    The inner loops run over row slices indexed from 0 (no negative-index wraparound, so
    LLVM vectorises them) and the kernel is serial: faster than a row-parallel form
    (docs/performance.md).
    """
    ry, rx = wh // 2, ww // 2
    h, w = padded.shape[0] - 2 * ry, padded.shape[1] - 2 * rx
    nbits = wh * ww - 1
    words = (nbits + 63) // 64
    out = np.zeros((h, w, words), np.uint64)
    acc = np.zeros(w, np.uint64)
    for y in range(h):
        centre = padded[y + ry, rx:rx + w]
        bit = 0
        for dy in range(wh):
            for dx in range(ww):
                if dy == ry and dx == rx:
                    continue
                row = padded[y + dy, dx:dx + w]
                sh = np.uint64(bit & 63)
                for t in range(w):
                    acc[t] |= np.uint64(row[t] < centre[t]) << sh
                bit += 1
                if (bit & 63) == 0 or bit == nbits:
                    o = out[y, :, (bit - 1) >> 6]
                    for t in range(w):
                        o[t] = acc[t]
                        acc[t] = 0
    return out


@numba.njit(cache=True, inline="always")
def _popcount(v: np.uint64) -> np.uint64:  # pragma: no cover - compiled
    v = v - ((v >> np.uint64(1)) & np.uint64(0x5555555555555555))
    v = (v & np.uint64(0x3333333333333333)) + ((v >> np.uint64(2)) & np.uint64(0x3333333333333333))
    v = (v + (v >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (v * np.uint64(0x0101010101010101)) >> np.uint64(56)  # LLVM turns this idiom into popcnt


@numba.njit(cache=True, parallel=True)
def _hamming_kernel(cl: np.ndarray, cr: np.ndarray, d_min: int, ndisp: int, out: np.ndarray) -> None:  # pragma: no cover
    h, w, words = cl.shape
    for y in numba.prange(h):
        for x in range(w):
            # indices i whose right pixel x - d_min - i lies inside [0, w)
            lo = max(0, x - d_min - w + 1)
            hi = min(ndisp, x - d_min + 1)
            for i in range(0, min(lo, ndisp)):
                out[y, x, i] = np.inf
            for i in range(max(hi, 0), ndisp):
                out[y, x, i] = np.inf
            base = x - d_min
            if words == 1:
                a = cl[y, x, 0]
                for i in range(lo, hi):
                    out[y, x, i] += np.float32(_popcount(a ^ cr[y, base - i, 0]))
            else:
                for i in range(lo, hi):
                    s = np.uint64(0)
                    for k in range(words):
                        s += _popcount(cl[y, x, k] ^ cr[y, base - i, k])
                    out[y, x, i] += np.float32(s)


@numba.njit(cache=True, parallel=True)
def _hamming_q_kernel(cl, cr, d_min, ndisp, scale, fill, out):  # pragma: no cover - compiled
    h, w, words = cl.shape
    for y in numba.prange(h):
        for x in range(w):
            lo = max(0, x - d_min - w + 1)
            hi = min(ndisp, x - d_min + 1)
            for i in range(0, min(lo, ndisp)):
                out[y, x, i] += fill
            for i in range(max(hi, 0), ndisp):
                out[y, x, i] += fill
            base = x - d_min
            if words == 1:
                a = cl[y, x, 0]
                row = out[y, x]
                for i in range(lo, hi):
                    row[i] += np.int16(_popcount(a ^ cr[y, base - i, 0])) * scale
            else:
                for i in range(lo, hi):
                    s = np.uint64(0)
                    for k in range(words):
                        s += _popcount(cl[y, x, k] ^ cr[y, base - i, k])
                    out[y, x, i] += np.int16(s) * scale


def census_transform(img: np.ndarray, window: int | tuple = 7) -> np.ndarray:
    """Census bit strings of a grey image.

    Args:
        img: (H, W) image (any real dtype).
        window: odd int or (h, w); the string has h*w - 1 bits.

    Returns:
        uint64 (H, W, words), bit k of the string in word k // 64 (row-major neighbour order).
    """
    wh, ww = parse_window(window)
    padded = np.pad(np.asarray(img, np.float32), ((wh // 2, wh // 2), (ww // 2, ww // 2)), mode="edge")
    return _census_kernel(padded, wh, ww)


def hamming_volume(cl: np.ndarray, cr: np.ndarray, d_min: int, d_max: int, out: np.ndarray | None = None) -> np.ndarray:
    """Hamming distances (H, W, D) float32 between census strings, +inf outside; adds into ``out``."""
    h, w, _ = cl.shape
    if out is None:
        out = np.zeros((h, w, d_max - d_min), np.float32)
    _hamming_kernel(cl, cr, int(d_min), int(d_max - d_min), out)
    return out


def census(
    left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, window: int | tuple = 7, aggregate: int | tuple = 1
) -> CostVolume:
    """Census/Hamming cost volume.

    Args:
        window: census window, odd int or (h, w) (e.g. (7, 9) fits one 64-bit word).
        aggregate: box window over which Hamming distances are summed (1 = none).

    Returns:
        CostVolume (H, W, d_max - d_min), values in [0, channels * (h*w - 1) * agg area],
        +inf where x - d leaves the right image.
    """
    win = parse_window(window)
    agg = parse_window(aggregate, "aggregate")
    L, R = as_channels(left), as_channels(right)
    out = np.zeros((L.shape[0], L.shape[1], d_max - d_min), np.float32)
    for c in range(L.shape[2]):
        hamming_volume(census_transform(L[:, :, c], win), census_transform(R[:, :, c], win), d_min, d_max, out)
    if agg != (1, 1):
        out = _aggregate(out, agg)
    return CostVolume(out, d_min)


def _aggregate(vol: np.ndarray, agg: tuple[int, int]) -> np.ndarray:
    """Box-sum each disparity plane of an (H, W, D) volume; inf samples stay inf."""
    inf = np.isinf(vol)
    finite = np.where(inf, np.float32(0), vol)
    out = box_sum(finite, agg).reshape(vol.shape)  # any disparity count: box_sum slices channels
    out[inf] = np.inf
    return out


def census_int16(
    left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, window: int | tuple = 7, scale: int = 1
) -> tuple[np.ndarray, int]:
    """Census/Hamming costs as scaled int16, for the fused SGM path of :mod:`rapnet.stereo`.

    Samples outside the right image hold the largest possible cost (all bits differ).

    Returns:
        (int16 (H, W, D) costs times ``scale``, cap) where cap is the largest possible
        unscaled cost (channels * (h*w - 1)).
    """
    win = parse_window(window)
    L, R = as_channels(left), as_channels(right)
    cap = L.shape[2] * (win[0] * win[1] - 1)
    out = np.zeros((L.shape[0], L.shape[1], d_max - d_min), np.int16)
    for c in range(L.shape[2]):
        fill = np.int16(scale * (win[0] * win[1] - 1))
        _hamming_q_kernel(census_transform(L[:, :, c], win), census_transform(R[:, :, c], win),
                          int(d_min), int(d_max - d_min), np.int16(scale), fill, out)
    return out, cap
