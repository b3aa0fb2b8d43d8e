"""Winner-take-all and the per-pixel helpers that read a cost volume directly.

>>> import numpy as np
>>> from rapnet.types import CostVolume
>>> cv = CostVolume(np.array([[[3, 1, 2], [np.inf, 5, 4]]], np.float32), d_min=2)
>>> wta(cv).data
array([[3., 4.]], dtype=float32)
"""

from __future__ import annotations

import numba
import numpy as np

from rapnet.types import CostVolume, Disparity

__all__ = ["wta", "wta_index", "right_wta_index", "index_to_disparity"]


def wta_index(cv: CostVolume) -> np.ndarray:
    """Index (int32 (H, W)) of the lowest cost per pixel; -1 where every sample is +inf."""
    idx = np.argmin(cv.cost, axis=2).astype(np.int32)
    best = np.take_along_axis(cv.cost, idx[:, :, None], axis=2)[:, :, 0]
    idx[~np.isfinite(best)] = -1
    return idx


def index_to_disparity(idx: np.ndarray, d_min: int) -> np.ndarray:
    """float32 disparities ``d_min + idx``; NaN where idx < 0."""
    out = idx.astype(np.float32) + np.float32(d_min)
    out[idx < 0] = np.nan
    return out


def wta(cv: CostVolume) -> Disparity:
    """Winner-take-all: the disparity of the lowest cost at each pixel (integer valued).

    Returns:
        Disparity (H, W) float32; NaN where every disparity left the image.
    """
    return Disparity(index_to_disparity(wta_index(cv), cv.d_min))


@numba.njit(cache=True, parallel=True)
def _right_wta(cost: np.ndarray, d_min: int) -> np.ndarray:  # pragma: no cover - compiled
    H, W, D = cost.shape
    out = np.full((H, W), -1, np.int32)
    for y in numba.prange(H):
        for xr in range(W):
            best = np.inf
            for i in range(D):
                x = xr + d_min + i
                if 0 <= x < W:
                    c = cost[y, x, i]
                    if c < best:
                        best = c
                        out[y, xr] = i
    return out


def right_wta_index(cv: CostVolume) -> np.ndarray:
    """WTA of the *right* view read from the left volume: C_R(x_r, d) = C_L(x_r + d, d).

    Returns:
        int32 (H, W) index per right pixel (disparity ``d_min + index``), -1 where none.
    """
    return _right_wta(cv.cost, cv.d_min)
