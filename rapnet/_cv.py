"""OpenCV calls on arrays with many channels (cost volumes), on OpenCV 4 and 5 alike.

OpenCV holds at most ``CV_CN_MAX`` channels in one Mat: 512 in OpenCV 4, 128 in
OpenCV 5. An (H, W, D) cost volume handed to ``cv2.boxFilter`` (or any other filter,
``cv2.remap``, ``cv2.resize`` ...) with D above that limit fails, e.g. with 160
disparities on OpenCV 5. :func:`per_channel` cuts the last axis into slices of at most
:func:`max_channels` channels, calls the function on each and puts the results back
together, so callers never see the limit. Only functions that treat channels
independently (filters, warps, resizes) may be applied this way.

>>> import cv2, numpy as np
>>> vol = np.ones((4, 5, 300), np.float32)
>>> per_channel(cv2.boxFilter, vol, cv2.CV_32F, (3, 3), normalize=False).shape
(4, 5, 300)
"""

from __future__ import annotations

import functools
from typing import Callable

import cv2
import numpy as np

__all__ = ["SAFE_MAX_CHANNELS", "max_channels", "per_channel"]

SAFE_MAX_CHANNELS = 128
"""A channel count every supported OpenCV (4.x: 512, 5.x: 128) accepts in one call."""

_PROBE_CEILING = 1024


def _accepts(n: int) -> bool:
    try:
        cv2.boxFilter(np.zeros((1, 1, n), np.float32), cv2.CV_32F, (1, 1))
    except (cv2.error, SystemError, TypeError, ValueError):
        return False
    return True


@functools.cache
def max_channels() -> int:
    """Channels per OpenCV call: the installed OpenCV's limit, capped at :data:`SAFE_MAX_CHANNELS`.

    The limit is found once by bisection on 1x1 images (a few microseconds). The cap
    keeps every function at a count known to work on both majors, since the probe
    exercises only one of them.
    """
    if not _accepts(1):
        return SAFE_MAX_CHANNELS  # the probe itself fails: trust the documented value
    lo, hi = 1, _PROBE_CEILING  # lo accepted; hi assumed refused unless probed otherwise
    if _accepts(hi):
        lo = hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if _accepts(mid) else (lo, mid)
    return min(lo, SAFE_MAX_CHANNELS)


def per_channel(fn: Callable[..., np.ndarray], arr: np.ndarray, *args, **kwargs) -> np.ndarray:
    """``fn(arr, *args, **kwargs)`` for an (H, W) or (H, W, C) array of any channel count C.

    Args:
        fn: an OpenCV function whose first argument is the source image and which treats
            channels independently; it must return a new array (no ``dst`` argument).
        arr: (H, W) or (H, W, C) array; C may exceed OpenCV's channel limit.
        *args, **kwargs: passed to ``fn`` unchanged.

    Returns:
        What ``fn`` returns; for C above :func:`max_channels`, the channel slices' results
        joined along the last axis into (H', W', C) (H', W' as ``fn`` gives them), also
        where a slice of one channel came back as (H', W').
    """
    a = np.asarray(arr)
    limit = max_channels()
    if a.ndim != 3 or a.shape[2] <= limit:
        return fn(a, *args, **kwargs)
    channels = a.shape[2]
    out = None
    for start in range(0, channels, limit):
        part = fn(np.ascontiguousarray(a[:, :, start:start + limit]), *args, **kwargs)
        if part.ndim == 2:
            part = part[:, :, None]
        if out is None:
            out = np.empty(part.shape[:2] + (channels,), part.dtype)
        out[:, :, start:start + part.shape[2]] = part
    return out
