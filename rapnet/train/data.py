"""Training data: scenes with ground truth, augmentation, dense crops.

A *crop* is everything one left window needs to be supervised densely: the left image
rows/columns that the tower reads for a ``crop_height x crop_width`` block of pixels, the
right *strip* that covers all ``D`` candidate matches of those pixels, and the true
disparity index of each pixel (``-1`` where masked: unknown, occluded, beyond ``D``, or
matching outside the right image). Images are normalised per image and zero padded by
half the receptive field before cutting, exactly as the full-image mode sees them, so
training and inference compute the same features at the borders too.

All randomness comes from one ``numpy.random.Generator`` owned by the caller, so a
resumed run draws the same crops as an uninterrupted one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from rapnet.errors import DatasetError, ShapeError
from rapnet.io.datasets import read_scene
from rapnet.train.config import AugmentConfig

__all__ = ["Scene", "find_scenes", "load_scene", "load_scenes", "split_scenes", "CropSampler", "Batch"]


@dataclass
class Scene:
    """One training pair in memory: grey float32 images in [0, 1] and the target.

    Attributes:
        left, right: (H, W) float32 in [0, 1].
        gt: (H, W) float32 left disparity, NaN = unknown.
        valid: (H, W) bool, True where ``gt`` may supervise (known and not occluded).
        name: scene folder.
    """

    left: np.ndarray
    right: np.ndarray
    gt: np.ndarray
    valid: np.ndarray
    name: str


def find_scenes(root: str | Path) -> list[Path]:
    """Scene folders (with left.png and right.png) under ``root``, recursively, sorted."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"training data folder not found: {root}")
    found = sorted(p.parent for p in root.rglob("left.png") if (p.parent / "right.png").is_file())
    if not found:
        raise DatasetError(f"{root}: no scenes (folders with left.png and right.png)")
    return found


def _grey01(img: np.ndarray) -> np.ndarray:
    a = img.astype(np.float32)
    if a.ndim == 3:
        a = a[..., 0] * 0.114 + a[..., 1] * 0.587 + a[..., 2] * 0.299
    scale = 65535.0 if img.dtype == np.uint16 else 255.0 if img.dtype == np.uint8 else 1.0
    return a / scale


def load_scene(path: Path) -> Scene:
    """Read one scene for training; DatasetError if it has no ground truth."""
    s = read_scene(path)
    if s.gt is None:
        raise DatasetError(f"{path}: no ground truth (gt.pfm); training needs it")
    valid = np.isfinite(s.gt) & (s.gt >= 0)
    if s.nonocc is not None:
        valid &= s.nonocc
    return Scene(_grey01(s.left), _grey01(s.right), s.gt.astype(np.float32), valid, str(path))


def load_scenes(paths: Sequence[Path], progress: bool = False) -> list[Scene]:
    """Load scenes (with a progress bar when asked)."""
    it = paths
    if progress:
        from tqdm import tqdm

        it = tqdm(paths, desc="loading scenes", unit="scene", leave=False)
    return [load_scene(p) for p in it]


def split_scenes(paths: list[Path], val_fraction: float) -> tuple[list[Path], list[Path]]:
    """Deterministic split: every k-th scene (k = round(1 / val_fraction)) is validation."""
    if val_fraction <= 0 or len(paths) < 2:
        return list(paths), []
    k = max(2, int(round(1.0 / val_fraction)))
    val = [p for i, p in enumerate(paths) if i % k == k - 1]
    train = [p for i, p in enumerate(paths) if i % k != k - 1]
    return train, val


@dataclass
class Batch:
    """Tensors of one step.

    Attributes:
        left: (B, 1, h + R - 1, w + R - 1) float32.
        right: (B, 1, h + R - 1, w + D - 1 + R - 1) float32; strip column j + D - 1 - i of
            left column j is disparity i.
        target: (B, h, w) int64 disparity index, -1 = masked.
        inside: (B, w, D) bool, True where the right pixel lies inside the image.
    """

    left: "object"
    right: "object"
    target: "object"
    inside: "object"


def _occlude(win: np.ndarray, rng: np.random.Generator) -> None:
    """Paste a flat box (the window's mean) into a normalised right window, in place.

    The targets stay: the left pixels whose match it hides must be scored from what
    surrounds them, as at a real occlusion (RAFT-Stereo's eraser; the issue's shortcut
    remover against matching by one pixel's value).
    """
    h, w = win.shape
    bh = int(rng.integers(max(2, h // 6), max(3, h // 2) + 1))
    bw = int(rng.integers(max(2, w // 8), max(3, w // 3) + 1))
    y0, x0 = int(rng.integers(0, h - bh + 1)), int(rng.integers(0, w - bw + 1))
    win[y0:y0 + bh, x0:x0 + bw] = win.mean()


class CropSampler:
    """Draws batches of dense crops from scenes with per-folder sampling weights.

    Args:
        groups: lists of scenes (one list per training folder).
        weights: sampling weight of each group (None = equal).
        receptive_field: R of the network.
        crop_height, crop_width: supervised pixels per crop (h, w).
        max_disp: D.
        augment: augmentation settings.
    """

    def __init__(self, groups: Sequence[Sequence[Scene]], weights: Optional[Sequence[float]],
                 receptive_field: int, crop_height: int, crop_width: int, max_disp: int,
                 augment: AugmentConfig) -> None:
        self.groups = [list(g) for g in groups]
        if not any(self.groups):
            raise DatasetError("no training scenes to sample from")
        self.w = np.array(weights if weights else [1.0] * len(groups), dtype=np.float64)
        if len(self.w) != len(self.groups):
            raise DatasetError(f"{len(self.w)} sampling weights for {len(self.groups)} groups of scenes")
        self.r, self.h, self.w_crop, self.d = receptive_field, crop_height, crop_width, max_disp
        self.augment = augment
        for g in self.groups:
            for s in g:
                self._check(s)

    def _check(self, s: Scene) -> None:
        if s.left.shape[0] < self.h or s.left.shape[1] < self.w_crop:
            raise ShapeError(
                f"crop {self.h}x{self.w_crop} (height x width) is larger than scene {s.name} "
                f"of {s.left.shape[0]}x{s.left.shape[1]}; choose a smaller crop"
            )

    def add_scenes(self, group: int, scenes: Sequence[Scene]) -> None:
        """Append scenes to a group (data that arrived while training)."""
        for s in scenes:
            self._check(s)
        self.groups[group].extend(scenes)

    @property
    def sizes(self) -> list[int]:
        return [len(g) for g in self.groups]

    def crop(self, scene: Scene, rng: np.random.Generator):
        """One crop (numpy): left, right strip, target, inside; see :class:`Batch`.

        Only the windows are augmented (fast); the per-image normalisation uses the
        statistics of the whole augmented image (estimated on every 3rd pixel and row, the
        noise variance added), and pixels outside the image are zero after it, exactly
        as the full-image mode pads.
        """
        H, W = scene.left.shape
        half, h, w, D = self.r // 2, self.h, self.w_crop, self.d
        y0 = int(rng.integers(0, H - h + 1))
        x0 = int(rng.integers(0, W - w + 1))
        ys = np.arange(y0 - half, y0 + h + half)
        lx = np.arange(x0 - half, x0 + w + half)
        rx = np.arange(x0 - (D - 1) - half, x0 + w + half)
        left = self._view(scene.left, ys, lx, rng)
        cfg = self.augment
        dy = float(rng.uniform(-cfg.vshift, cfg.vshift)) if cfg.enabled and cfg.vshift > 0 else 0.0
        right = self._view(scene.right, ys, rx, rng, dy)
        if cfg.enabled and cfg.occlude_prob > 0 and rng.random() < cfg.occlude_prob:
            _occlude(right, rng)
        xs = x0 + np.arange(w)
        inside = (xs[:, None] - np.arange(D)[None, :]) >= 0  # (w, D)
        gt = scene.gt[y0:y0 + h, x0:x0 + w]
        ok = scene.valid[y0:y0 + h, x0:x0 + w] & np.isfinite(gt)
        t = np.where(ok, np.rint(np.nan_to_num(gt, nan=-1.0)), -1).astype(np.int64)
        t[(t >= D) | (t < 0) | (xs[None, :] - t < 0)] = -1
        if self.augment.enabled and rng.random() < self.augment.vflip_prob:
            left, right, t = left[::-1], right[::-1], t[::-1]  # rows stay epipolar lines
        return np.ascontiguousarray(left), np.ascontiguousarray(right), np.ascontiguousarray(t), inside

    def _view(self, img: np.ndarray, ys: np.ndarray, xs: np.ndarray, rng: np.random.Generator,
              dy: float = 0.0) -> np.ndarray:
        """Window ``ys x xs`` of one view: augmented, normalised, zero outside the image.

        ``dy`` reads the rows ``ys + dy`` instead (linear between rows): the vertical
        misalignment of a real rig, which the right view gets under ``augment.vshift``.
        """
        H, W = img.shape
        cols = np.clip(xs, 0, W - 1)
        if dy:
            y = ys + dy
            y0 = np.floor(y).astype(np.int64)
            f = (y - y0).astype(np.float32)[:, None]
            lo = np.asarray(img[np.clip(y0, 0, H - 1)][:, cols], dtype=np.float32)
            hi = np.asarray(img[np.clip(y0 + 1, 0, H - 1)][:, cols], dtype=np.float32)
            win = lo * (1 - f) + hi * f
        else:
            win = np.asarray(img[np.clip(ys, 0, H - 1)][:, cols], dtype=np.float32)
        outside = ((ys < 0) | (ys >= H))[:, None] | ((xs < 0) | (xs >= W))[None, :]
        cfg = self.augment
        if not cfg.enabled:
            full = np.asarray(img, dtype=np.float32)
            mean, std = float(full.mean()), float(full.std())
        else:
            g = rng.uniform(1 - cfg.gamma, 1 + cfg.gamma)
            a, b = rng.uniform(1 - cfg.gain, 1 + cfg.gain), rng.uniform(-cfg.bias, cfg.bias)
            blur = rng.random() < cfg.blur_prob
            sigma_b = float(rng.uniform(0.3, 1.2))
            sigma = float(rng.uniform(0.0, cfg.noise))
            photo = lambda x: np.power(np.clip(x, 0.0, 1.0), g) * a + b  # noqa: E731
            sub = photo(np.asarray(img[::3, ::3], dtype=np.float32))
            mean, std = float(sub.mean()), float(np.sqrt(sub.var() + sigma ** 2))
            win = photo(win)
            if blur:
                import cv2

                win = cv2.GaussianBlur(win, (0, 0), sigma_b)
            if sigma > 0:
                win = win + rng.standard_normal(win.shape).astype(np.float32) * np.float32(sigma)
        out = (win - mean) / max(std, 1e-6)
        out[outside] = 0.0
        return out.astype(np.float32)

    def sample(self, rng: np.random.Generator, batch_size: int) -> Batch:
        """A batch of ``batch_size`` crops as torch tensors."""
        import torch

        active = [i for i, g in enumerate(self.groups) if g and self.w[i] > 0]
        if not active:
            raise DatasetError("no training scenes with a positive sampling weight")
        p = self.w[active] / self.w[active].sum()
        parts = []
        for _ in range(batch_size):
            g = self.groups[active[int(rng.choice(len(active), p=p))]]
            parts.append(self.crop(g[int(rng.integers(0, len(g)))], rng))
        stack = lambda i, dt: torch.from_numpy(np.ascontiguousarray(np.stack([p[i] for p in parts]), dtype=dt))  # noqa: E731
        return Batch(stack(0, np.float32)[:, None], stack(1, np.float32)[:, None],
                     stack(2, np.int64), torch.from_numpy(np.stack([p[3] for p in parts])))
