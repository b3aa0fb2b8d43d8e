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

__all__ = ["wta", "wta_index", "right_wta_index", "winners", "index_to_disparity"]


def wta_index(cv: CostVolume) -> np.ndarray:
    """Index (int32 (H, W)) of the lowest cost per pixel; -1 where every sample is +inf."""
    return _winners(cv.cost, cv.d_min, False)[0]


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


@numba.njit(cache=True, parallel=True, fastmath={"nnan", "nsz", "reassoc", "arcp", "contract"})
def _winners(cost: np.ndarray, d_min: int, want_right: bool):  # pragma: no cover - compiled
    """Left and (optionally) right WTA indices in one pass over each row.

    Minimum first (a vectorised reduction), then the first index holding it: ties go to
    the smallest disparity, as np.argmin. Right view: walk C_L(x_r + d, d) per right pixel.
    """
    H, W, D = cost.shape
    left = np.full((H, W), -1, np.int32)
    right = np.full((H, W) if want_right else (1, 1), -1, np.int32)
    for y in numba.prange(H):
        for x in range(W):
            c = cost[y, x]
            m = np.float32(np.inf)
            for i in range(D):
                v = c[i]
                m = v if v < m else m
            if m < np.inf:
                for i in range(D):
                    if c[i] == m:
                        left[y, x] = i
                        break
        if want_right:
            for xr in range(W):
                lo = max(0, -d_min - xr)
                hi = min(D, W - d_min - xr)
                m = np.float32(np.inf)
                bi = -1
                for i in range(lo, hi):
                    v = cost[y, xr + d_min + i, i]
                    better = v < m
                    m = v if better else m
                    bi = i if better else bi
                right[y, xr] = bi
    return left, right


def winners(cv: CostVolume) -> tuple[np.ndarray, np.ndarray]:
    """Left and right WTA indices (int32 (H, W) each, -1 where none) in one pass.

    The right index of right pixel x_r is the lowest C_L(x_r + d, d) over d (ties: the
    smallest left x, i.e. the smallest disparity).
    """
    return _winners(cv.cost, cv.d_min, True)


def right_wta_index(cv: CostVolume) -> np.ndarray:
    """WTA of the *right* view read from the left volume: C_R(x_r, d) = C_L(x_r + d, d).

    Returns:
        int32 (H, W) index per right pixel (disparity ``d_min + index``), -1 where none.
    """
    return _winners(cv.cost, cv.d_min, True)[1]
