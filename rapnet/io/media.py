"""Pictures of an episode: an image strip (PNG grid) and a video (MP4) of annotated frames."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from rapnet.errors import FormatError, ShapeError
from rapnet.io.atomic import atomic_path

__all__ = ["tile_frames", "write_strip", "write_video"]


def _check(frames: Sequence[np.ndarray]) -> list[np.ndarray]:
    if len(frames) == 0:
        raise ShapeError("no frames to write")
    out = []
    for k, f in enumerate(frames):
        f = np.asarray(f)
        if f.dtype != np.uint8 or f.ndim not in (2, 3):
            raise ShapeError(f"frame {k}: expected uint8 (H, W) or (H, W, 3), got {f.dtype} {f.shape}")
        out.append(cv2.cvtColor(f, cv2.COLOR_GRAY2BGR) if f.ndim == 2 else f)
    return out


def tile_frames(frames: Sequence[np.ndarray], cols: int = 4, width: int = 320) -> np.ndarray:
    """The frames resized to ``width`` columns each and tiled ``cols`` to a row (BGR uint8)."""
    frames = _check(frames)
    h0, w0 = frames[0].shape[:2]
    h = max(1, round(h0 * width / w0))
    tiles = [cv2.resize(f, (width, h), interpolation=cv2.INTER_AREA) for f in frames]
    cols = max(1, min(cols, len(tiles)))
    rows = -(-len(tiles) // cols)
    grid = np.zeros((rows * h, cols * width, 3), np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, cols)
        grid[r * h:(r + 1) * h, c * width:(c + 1) * width] = t
    return grid


def write_strip(frames: Sequence[np.ndarray], path: str | os.PathLike, cols: int = 4, width: int = 320) -> Path:
    """Write the tiled frames as one PNG (atomically)."""
    grid = tile_frames(frames, cols, width)
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), grid):
            raise FormatError(f"could not write {path} (OpenCV knows no writer for its suffix)")
    return Path(path)


def write_video(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: float = 2.0) -> Path:
    """Write the frames as an MP4 (mp4v) video, atomically; all frames take the first's size."""
    frames = _check(frames)
    h, w = frames[0].shape[:2]
    with atomic_path(path) as tmp:
        vw = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
        if not vw.isOpened():
            raise FormatError(f"could not open a video writer for {path} (this OpenCV build has no MP4 encoder)")
        try:
            for f in frames:
                vw.write(f if f.shape[:2] == (h, w) else cv2.resize(f, (w, h)))
        finally:
            vw.release()
    return Path(path)
