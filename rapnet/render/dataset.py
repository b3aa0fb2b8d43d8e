"""A torch Dataset over rendered folders (``rapnet render`` output, or any folder in the
rapnet layout with ``gt.pfm``).

Each item is a dict:

* ``left``, ``right``: float32 tensors (C, H, W) in [0, 1], RGB (C = 3) or grey (C = 1).
* ``disp``: float32 (H, W) LEFT disparity in pixels (x_right = x_left - d), NaN unknown.
* ``nonocc``: bool (H, W), True = visible in both views (all finite pixels if the folder
  has no nonocc.png).
* ``name``: the sample folder's path (str).

With ``crop=(h, w)`` a random window of that size is cut (the same for all fields); the
window depends on (seed, epoch, index) only, so runs repeat exactly. torch is imported
here only; the rest of rapnet.render does not need it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from rapnet.errors import DatasetError, ShapeError
from rapnet.io.pfm import read_pfm

__all__ = ["RenderedStereoDataset", "find_samples"]


def find_samples(roots: Sequence[str | os.PathLike] | str | os.PathLike, skip_unaccepted: bool = False) -> list[Path]:
    """Sample folders (holding left.png, right.png and gt.pfm) under ``roots``, sorted per root.

    With ``skip_unaccepted``, samples whose meta.json says ``"accepted": false`` (no scene
    draw passed the renderer's checks) are left out.

    Raises:
        DatasetError: a root does not exist or none holds a sample.
    """
    if isinstance(roots, (str, os.PathLike)):
        roots = [roots]
    out: list[Path] = []
    for r in roots:
        p = Path(r)
        if not p.is_dir():
            raise DatasetError(f"rendered dataset folder not found: {p}")
        if (p / "left.png").is_file():
            cands = [p]
        else:
            cands = sorted(c for c in p.iterdir() if c.is_dir() and not c.name.startswith("."))
        found = [c for c in cands if all((c / f).is_file() for f in ("left.png", "right.png", "gt.pfm"))]
        if skip_unaccepted:
            found = [c for c in found if _accepted(c)]
        out += found
    if not out:
        raise DatasetError(f"no samples (left.png, right.png, gt.pfm) under {[str(r) for r in roots]}")
    return out


def _accepted(sample: Path) -> bool:
    import json

    meta = sample / "meta.json"
    if not meta.is_file():
        return True
    try:
        return bool(json.loads(meta.read_text()).get("accepted", True))
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{meta}: invalid JSON ({exc})") from exc


class RenderedStereoDataset(Dataset):
    """Stereo pairs with ground truth from one or more rendered folders.

    Args:
        roots: folder(s) of samples (``rapnet render --out``) or single sample folders.
        crop: optional (height, width) of random crops; must fit every image.
        gray: return one grey channel instead of RGB.
        seed: seed of the crop positions.
        skip_unaccepted: leave out samples the renderer flagged (meta.json "accepted": false).
    """

    def __init__(self, roots, crop: tuple[int, int] | None = None, gray: bool = False, seed: int = 0,
                 skip_unaccepted: bool = False) -> None:
        self.samples = find_samples(roots, skip_unaccepted)
        if crop is not None and (len(crop) != 2 or min(crop) < 1):
            raise ShapeError(f"crop must be (height, width) with positive sides, got {crop}")
        self.crop = None if crop is None else (int(crop[0]), int(crop[1]))
        self.gray = bool(gray)
        self.seed = int(seed)
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        """Change the crop positions for a new epoch (deterministically)."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.samples)

    def _image(self, path: Path) -> np.ndarray:
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE if self.gray else cv2.IMREAD_COLOR)
        if img is None:
            raise DatasetError(f"cannot read image {path}")
        if self.gray:
            return img[None].astype(np.float32) / 255.0
        return np.ascontiguousarray(img[..., ::-1].transpose(2, 0, 1)).astype(np.float32) / 255.0

    def __getitem__(self, index: int) -> dict:
        p = self.samples[index]
        left, right = self._image(p / "left.png"), self._image(p / "right.png")
        disp = read_pfm(p / "gt.pfm").astype(np.float32)
        if disp.ndim != 2 or disp.shape != left.shape[1:] or right.shape != left.shape:
            raise ShapeError(f"{p}: left {left.shape}, right {right.shape} and gt.pfm {disp.shape} disagree")
        disp[~np.isfinite(disp)] = np.nan
        if (p / "nonocc.png").is_file():
            nonocc = cv2.imread(str(p / "nonocc.png"), cv2.IMREAD_GRAYSCALE) > 127
        else:
            nonocc = np.isfinite(disp)
        if self.crop is not None:
            ch, cw = self.crop
            h, w = disp.shape
            if ch > h or cw > w:
                raise ShapeError(f"crop {ch}x{cw} does not fit the {h}x{w} sample {p}")
            rng = np.random.default_rng([self.seed, self.epoch, int(index)])
            y0, x0 = int(rng.integers(0, h - ch + 1)), int(rng.integers(0, w - cw + 1))
            sl = (slice(y0, y0 + ch), slice(x0, x0 + cw))
            left, right = left[:, sl[0], sl[1]], right[:, sl[0], sl[1]]
            disp, nonocc = disp[sl], nonocc[sl]
        return {"left": torch.from_numpy(np.ascontiguousarray(left)),
                "right": torch.from_numpy(np.ascontiguousarray(right)),
                "disp": torch.from_numpy(np.ascontiguousarray(disp)),
                "nonocc": torch.from_numpy(np.ascontiguousarray(nonocc)), "name": str(p)}
