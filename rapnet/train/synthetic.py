"""Tiny synthetic stereo pairs with exact ground truth (for tests and smoke runs).

A random texture is shifted by a known disparity: a fronto-parallel background at
``d_bg`` and a rectangle in front at ``d_fg``; pixels of the background hidden in the
right view (occluded) are marked in ``nonocc``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rapnet.io.datasets import write_scene

__all__ = ["textured_pair", "write_synthetic_dataset"]


def _texture(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    import cv2

    t = rng.random((h, w)).astype(np.float32)
    t = cv2.GaussianBlur(t, (0, 0), 0.8)
    t = (t - t.min()) / max(float(t.max() - t.min()), 1e-6)
    return t


def textured_pair(rng: np.random.Generator, height: int = 32, width: int = 48,
                  d_bg: int = 3, d_fg: int = 7, box: tuple[int, int, int, int] | None = None):
    """A pair with integer disparities.

    Args:
        rng: random generator.
        height, width: image size.
        d_bg, d_fg: background and foreground disparities (pixels, >= 0).
        box: (y0, y1, x0, x1) of the foreground in the left image; default the centre.

    Returns:
        left, right (uint8 (H, W)), gt (float32 (H, W)), nonocc (bool (H, W)).
    """
    h, w = height, width
    y0, y1, x0, x1 = box or (h // 4, 3 * h // 4, w // 3, 2 * w // 3)
    if x0 - d_fg < 0 or not (0 <= d_bg < w and 0 <= d_fg < w):
        raise ValueError(f"foreground box {box} with disparity {d_fg} leaves the right image")
    bg, fg, extra = _texture(rng, h, w), _texture(rng, h, w), _texture(rng, h, w)
    rows = np.zeros(h, bool)
    rows[y0:y1] = True
    xs = np.arange(w)
    in_box = rows[:, None] & ((xs >= x0) & (xs < x1))[None, :]
    right = bg.copy()  # textures live in right-image coordinates
    right[y0:y1, x0 - d_fg:x1 - d_fg] = fg[y0:y1, x0 - d_fg:x1 - d_fg]
    src_bg = xs - d_bg
    left = np.where(src_bg[None, :] >= 0, bg[:, np.clip(src_bg, 0, w - 1)], extra)
    left = np.where(in_box, fg[:, np.clip(xs - d_fg, 0, w - 1)], left)
    gt = np.where(in_box, float(d_fg), float(d_bg)).astype(np.float32)
    hidden = rows[:, None] & ((src_bg >= x0 - d_fg) & (src_bg < x1 - d_fg))[None, :]
    nonocc = (xs[None, :] - gt >= 0) & (in_box | ~hidden)
    to8 = lambda a: np.clip(a * 255.0 + 0.5, 0, 255).astype(np.uint8)  # noqa: E731
    return to8(left), to8(right), gt, nonocc


def write_synthetic_dataset(root: str | Path, n: int, seed: int = 0, height: int = 32,
                            width: int = 48, max_disp: int = 8) -> Path:
    """Write ``n`` synthetic scenes in the rapnet layout (left/right.png, gt.pfm,
    nonocc.png, meta.json) under ``root``; returns ``root``."""
    root = Path(root)
    rng = np.random.default_rng(seed)
    for i in range(n):
        d_bg = int(rng.integers(0, max_disp // 2))
        d_fg = int(rng.integers(d_bg + 1, max_disp))
        left, right, gt, nonocc = textured_pair(rng, height, width, d_bg, d_fg)
        write_scene(root / f"scene{i:04d}", left, right, gt, nonocc, {"ndisp": max_disp, "synthetic": True})
    return root
