"""The five window costs of the RAP course: SAD, SSD, ZSAD, locally scaled SAD, NCC.

Formulas (window W centred on the left pixel p, disparity d, q = p - (d, 0)):

* SAD   = sum_W |I1(p) - I2(q)|
* SSD   = sum_W (I1(p) - I2(q))^2
* ZSAD  = sum_W |I1(p) - m1(p) - I2(q) + m2(q)|, m = local mean over W around each pixel
* LSSAD = sum_W |I1(p) - m1(p) / m2(q) * I2(q)|
* NCC   = 1 - sum_W I1 I2 / sqrt(sum_W I1^2 * sum_W I2^2)  (zero_mean=True: ZNCC)

As in the course table, the local means ``m`` are indexed by each summed pixel, which
makes every cost a per-pixel image followed by a box sum: O(H*W*D) whatever the window.
Colour images sum the per-pixel cost over channels (NCC: channels are summed in its
three sums). Values are in the input's range (0..255 for uint8), so SAD with a 5x5
window on uint8 grey lies in [0, 25*255]. Borders: see :mod:`rapnet.cost.window`.

>>> import numpy as np
>>> left = np.array([[0, 1, 2, 3]], np.uint8)
>>> right = np.array([[1, 2, 3, 9]], np.uint8)
>>> sad(left, right, 0, 2, window=1).cost[0]
array([[ 1., inf],
       [ 1.,  0.],
       [ 1.,  0.],
       [ 6.,  0.]], dtype=float32)
"""

from __future__ import annotations

import numpy as np

from rapnet.cost.window import as_channels, assemble, box_mean, box_sum, parse_window, shift_right
from rapnet.types import CostVolume

__all__ = ["sad", "ssd", "zsad", "lssad", "ncc"]

_EPS = np.float32(1e-6)


def sad(left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, window: int | tuple = 5) -> CostVolume:
    """Sum of absolute differences over a window. Returns CostVolume (H, W, d_max - d_min)."""
    win = parse_window(window)
    L, R = as_channels(left), as_channels(right)
    return assemble(L.shape[:2], d_min, d_max,
                    lambda d: box_sum(np.abs(L - shift_right(R, d)).sum(axis=2), win))


def ssd(left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, window: int | tuple = 5) -> CostVolume:
    """Sum of squared differences over a window. Returns CostVolume (H, W, d_max - d_min)."""
    win = parse_window(window)
    L, R = as_channels(left), as_channels(right)
    return assemble(L.shape[:2], d_min, d_max,
                    lambda d: box_sum(np.square(L - shift_right(R, d)).sum(axis=2), win))


def zsad(left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, window: int | tuple = 5) -> CostVolume:
    """Zero-mean SAD: SAD of the images minus their local means (same window)."""
    win = parse_window(window)
    L, R = as_channels(left), as_channels(right)
    Lz = L - box_mean(L, win).reshape(L.shape)
    Rz = R - box_mean(R, win).reshape(R.shape)
    return assemble(L.shape[:2], d_min, d_max,
                    lambda d: box_sum(np.abs(Lz - shift_right(Rz, d)).sum(axis=2), win))


def lssad(left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, window: int | tuple = 5) -> CostVolume:
    """Locally scaled SAD: the right image scaled by the ratio of local means m1(p)/m2(q).

    Robust to a gain (exposure) difference between the views. Means are floored at 1e-6.
    """
    win = parse_window(window)
    L, R = as_channels(left), as_channels(right)
    mL = box_mean(L, win).reshape(L.shape)
    mR = np.maximum(box_mean(R, win).reshape(R.shape), _EPS)

    def plane(d: int) -> np.ndarray:
        Rs, mRs = shift_right(R, d), shift_right(mR, d)
        return box_sum(np.abs(L - (mL / mRs) * Rs).sum(axis=2), win)

    return assemble(L.shape[:2], d_min, d_max, plane)


def ncc(
    left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, window: int | tuple = 5, zero_mean: bool = False
) -> CostVolume:
    """1 - normalised cross-correlation over a window (lower is better, in [0, 2]).

    Args:
        zero_mean: subtract the local means first (ZNCC, invariant to gain and offset).

    A window without energy (a flat patch, or zero images) gets cost 1 (no correlation).
    """
    win = parse_window(window)
    L, R = as_channels(left), as_channels(right)
    if zero_mean:
        L = L - box_mean(L, win).reshape(L.shape)
        R = R - box_mean(R, win).reshape(R.shape)
    eL = box_sum(np.square(L).sum(axis=2), win)

    def plane(d: int) -> np.ndarray:
        Rs = shift_right(R, d)
        num = box_sum((L * Rs).sum(axis=2), win)
        den = np.sqrt(np.maximum(eL * box_sum(np.square(Rs).sum(axis=2), win), 0.0))
        out = np.ones_like(num)
        ok = den > _EPS
        out[ok] = 1.0 - num[ok] / den[ok]
        return out

    return assemble(L.shape[:2], d_min, d_max, plane)
