"""Window helpers shared by the classical costs: image preparation, box sums, shifts.

Border rule (one rule for every windowed cost): the right image is sampled at
``clip(x - d, 0, W - 1)`` and the per-pixel cost image is extended by edge replication
where a window reaches past the image; the whole sample is ``+inf`` only where the
window *centre* ``x - d`` leaves the right image.
"""

from __future__ import annotations

from typing import Callable, Sequence

import cv2
import numpy as np

from rapnet._cv import per_channel
from rapnet.errors import ValueRangeError
from rapnet.types import CostVolume

__all__ = ["as_channels", "parse_window", "box_sum", "box_mean", "shift_right", "invalid_columns", "assemble"]


def as_channels(img: np.ndarray) -> np.ndarray:
    """float32 (H, W, C) view of an image in its own value range (0..255 for uint8)."""
    a = np.asarray(img)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.shape[2] == 4:
        a = a[:, :, :3]
    return np.ascontiguousarray(a, dtype=np.float32)


def parse_window(window: int | Sequence[int], name: str = "window") -> tuple[int, int]:
    """``window`` as (height, width) odd positive ints; an int means a square window."""
    if isinstance(window, (int, np.integer)) and not isinstance(window, bool):
        hw = (int(window), int(window))
    elif isinstance(window, (list, tuple)) and len(window) == 2 and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in window
    ):
        hw = (int(window[0]), int(window[1]))
    else:
        raise ValueRangeError(f"{name} must be an odd int or (height, width) of odd ints, got {window!r}")
    if min(hw) < 1 or hw[0] % 2 == 0 or hw[1] % 2 == 0:
        raise ValueRangeError(f"{name} sides must be odd and >= 1, got {hw}")
    return hw


def box_sum(img: np.ndarray, window: tuple[int, int]) -> np.ndarray:
    """Sum over a (h, w) window centred on each pixel, edges replicated; float32, O(1) per pixel.

    ``img`` is (H, W) or (H, W, C) with any C (a cost volume's disparities included: OpenCV's
    channel limit is handled by :func:`rapnet._cv.per_channel`).
    """
    h, w = window
    if h == 1 and w == 1:
        return np.asarray(img, np.float32)
    return per_channel(cv2.boxFilter, np.asarray(img, np.float32), cv2.CV_32F, (w, h), normalize=False,
                       borderType=cv2.BORDER_REPLICATE)


def box_mean(img: np.ndarray, window: tuple[int, int]) -> np.ndarray:
    """Mean over a (h, w) window centred on each pixel, edges replicated; float32."""
    return box_sum(img, window) / np.float32(window[0] * window[1])


def shift_right(right: np.ndarray, d: int) -> np.ndarray:
    """The right image sampled at ``clip(x - d, 0, W - 1)``: aligned with the left at disparity d."""
    width = right.shape[1]
    out = np.empty_like(right)
    if d >= 0:
        out[:, d:] = right[:, : width - d]
        out[:, :d] = right[:, :1]
    else:
        out[:, : width + d] = right[:, -d:]
        out[:, width + d:] = right[:, -1:]
    return out


def invalid_columns(width: int, d: int) -> slice:
    """Columns whose match ``x - d`` lies outside an image ``width`` wide (as one slice)."""
    return slice(0, d) if d >= 0 else slice(width + d, width)


def assemble(shape: tuple[int, int], d_min: int, d_max: int, plane: Callable[[int], np.ndarray]) -> CostVolume:
    """Build an (H, W, D) volume from per-disparity planes ``plane(d) -> (H, W)``, inf outside.

    Planes are stacked disparity-first (contiguous writes) and transposed once at the end.
    """
    h, w = shape
    stack = np.empty((d_max - d_min, h, w), np.float32)
    for i, d in enumerate(range(d_min, d_max)):
        p = stack[i]
        p[...] = plane(d)
        p[:, invalid_columns(w, d)] = np.inf
    cost = np.ascontiguousarray(stack.transpose(1, 2, 0))
    return CostVolume(cost, d_min)
