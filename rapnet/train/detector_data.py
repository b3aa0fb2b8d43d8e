"""Training data of the brick detector: rendered bins -> crops with CenterNet targets.

Each rendered sample is held in memory as its RGB left image and its instance-id image
with a table id -> colour class (0 = background, table, tray, distractors). A crop is cut
around a random brick (or anywhere), scaled, flipped/rotated, photometrically jittered
(brightness and contrast only, never the hue: colour is the class), and its targets are
computed from the *cropped* id image, so bricks cut by the crop's border get the box of
what is left of them, as the detector sees bricks cut by the image border.

Targets at 1/4 resolution (:data:`rapnet.perception.bricknet.OUT_STRIDE`): an
elliptical Gaussian per brick centre in its colour's heatmap (sigma = box side / 6),
log box size and sub-cell centre offset at the centre cell, and the colour class of
every cell for the segmentation head. All randomness comes from the caller's generator
(a resumed run draws the same crops).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from rapnet.errors import DatasetError
from rapnet.perception.bricknet import OUT_STRIDE
from rapnet.perception.evaluate import read_instances

__all__ = ["BinSample", "load_bin_sample", "find_bin_samples", "DetBatch", "DetSampler", "make_targets"]


@dataclass
class BinSample:
    """One rendered bin in memory: ``image`` (H, W, 3) uint8 RGB, ``ids`` (H, W) uint16,
    ``cls_of_id`` (max_id + 1,) uint8 colour class + 1 per id (0 = not a brick)."""

    image: np.ndarray
    ids: np.ndarray
    cls_of_id: np.ndarray
    name: str


def find_bin_samples(roots: Sequence[str | os.PathLike]) -> list[Path]:
    """Sample folders (left.png + masks.png + objects.json) under the roots, sorted."""
    out = []
    for r in roots:
        r = Path(r)
        if not r.is_dir():
            raise DatasetError(f"training data folder not found: {r}")
        out += sorted(p.parent for p in r.rglob("masks.png") if (p.parent / "left.png").is_file()
                      and (p.parent / "objects.json").is_file())
    if not out:
        raise DatasetError(f"no rendered bin samples (left.png, masks.png, objects.json) under {list(map(str, roots))}")
    return out


def load_bin_sample(path: str | os.PathLike, classes: Sequence[str]) -> BinSample:
    """Read a sample; bricks of colours outside ``classes`` count as background."""
    ids, objects = read_instances(path)
    img = cv2.imread(str(Path(path) / "left.png"), cv2.IMREAD_COLOR)
    if img is None or img.shape[:2] != ids.shape:
        raise DatasetError(f"{path}: left.png is unreadable or not the size of masks.png")
    index = {c: i + 1 for i, c in enumerate(classes)}
    table = np.zeros(int(ids.max()) + 1, np.uint8)
    for o in objects:
        i = int(o["id"])
        if str(o.get("class", "")).startswith("brick_") and i < len(table):
            table[i] = index.get(str(o.get("colour")), 0)
    return BinSample(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), ids.astype(np.uint16), table, str(path))


@dataclass
class DetBatch:
    """Numpy batch: ``image`` (B, 3, h, w) float32 in [0, 1]; at (h/4, w/4): ``heat``
    (B, C, .) float32, ``size``/``offset`` (B, 2, .) float32, ``centre`` (B, 1, .) float32
    (1 at centre cells), ``seg`` (B, .) int64 class + 1 (0 background)."""

    image: np.ndarray
    heat: np.ndarray
    size: np.ndarray
    offset: np.ndarray
    centre: np.ndarray
    seg: np.ndarray


def _gaussian(heat: np.ndarray, cx: float, cy: float, sx: float, sy: float) -> None:
    h, w = heat.shape
    x0, x1 = max(0, int(cx - 3 * sx)), min(w, int(cx + 3 * sx) + 2)
    y0, y1 = max(0, int(cy - 3 * sy)), min(h, int(cy + 3 * sy) + 2)
    if x0 >= x1 or y0 >= y1:
        return
    xs = np.arange(x0, x1, dtype=np.float32)[None, :]
    ys = np.arange(y0, y1, dtype=np.float32)[:, None]
    g = np.exp(-0.5 * (((xs - cx) / sx) ** 2 + ((ys - cy) / sy) ** 2))
    np.maximum(heat[y0:y1, x0:x1], g, out=heat[y0:y1, x0:x1])


def make_targets(ids: np.ndarray, cls_of_id: np.ndarray, n_classes: int, min_pixels: int = 20):
    """CenterNet targets of one (h, w) id image (h, w multiples of OUT_STRIDE).

    Returns:
        heat (C, h/4, w/4), size (2, .), offset (2, .), centre (1, .) float32 and seg
        (h/4, w/4) int64, as in :class:`DetBatch`. Bricks with fewer than ``min_pixels``
        visible pixels get no centre (their cells still carry their class in ``seg``).
    """
    from scipy import ndimage

    s = OUT_STRIDE
    H, W = ids.shape[0] // s, ids.shape[1] // s
    heat = np.zeros((n_classes, H, W), np.float32)
    size = np.zeros((2, H, W), np.float32)
    offset = np.zeros((2, H, W), np.float32)
    centre = np.zeros((1, H, W), np.float32)
    lut = np.zeros(max(int(ids.max()) + 1, len(cls_of_id)), np.int64)
    lut[: len(cls_of_id)] = cls_of_id
    seg = lut[ids[s // 2::s, s // 2::s][:H, :W]]
    counts = np.bincount(ids.ravel())
    for i, sl in enumerate(ndimage.find_objects(ids.astype(np.int32)), start=1):
        if sl is None or i >= len(cls_of_id) or cls_of_id[i] == 0 or counts[i] < min_pixels:
            continue
        c = int(cls_of_id[i]) - 1
        ys, xs = sl
        bw, bh = (xs.stop - xs.start) / s, (ys.stop - ys.start) / s
        u, v = (xs.start + xs.stop) / (2 * s) - 0.5, (ys.start + ys.stop) / (2 * s) - 0.5
        iu, iv = min(max(int(math.floor(u)), 0), W - 1), min(max(int(math.floor(v)), 0), H - 1)
        _gaussian(heat[c], u, v, max(bw / 6, 0.5), max(bh / 6, 0.5))
        heat[c, iv, iu] = 1.0
        size[:, iv, iu] = (math.log(max(bw, 0.25)), math.log(max(bh, 0.25)))
        offset[:, iv, iu] = (u - iu, v - iv)
        centre[0, iv, iu] = 1.0
    return heat, size, offset, centre, seg


class DetSampler:
    """Random training crops of :class:`BinSample` s.

    Args:
        samples: the scenes.
        n_classes: colour classes.
        crop: (h, w) of a crop, multiples of 16.
        scale: (low, high) range of the zoom drawn per crop (log-uniform).
        brick_centred: probability that a crop is centred near a brick rather than anywhere.
        min_pixels: visible pixels a brick needs to be a target centre.
    """

    def __init__(self, samples: Sequence[BinSample], n_classes: int, crop: tuple[int, int] = (256, 256),
                 scale: tuple[float, float] = (0.8, 1.25), brick_centred: float = 0.8, min_pixels: int = 20) -> None:
        if not samples:
            raise DatasetError("the detector sampler needs at least one sample")
        if crop[0] % 16 or crop[1] % 16:
            raise DatasetError(f"crop {crop} must be multiples of 16")
        self.samples, self.n_classes, self.crop = list(samples), int(n_classes), tuple(crop)
        self.scale, self.brick_centred, self.min_pixels = tuple(scale), float(brick_centred), int(min_pixels)
        self._bricks = [np.argwhere(s.cls_of_id[np.minimum(s.ids, len(s.cls_of_id) - 1)][::8, ::8] > 0) * 8
                        for s in self.samples]

    def _cut(self, gen: np.random.Generator) -> tuple[np.ndarray, np.ndarray, BinSample]:
        i = int(gen.integers(len(self.samples)))
        s, pts = self.samples[i], self._bricks[i]
        ch, cw = self.crop
        z = float(np.exp(gen.uniform(np.log(self.scale[0]), np.log(self.scale[1]))))
        sh, sw = int(round(ch / z)), int(round(cw / z))   # source window
        H, W = s.ids.shape
        if len(pts) and gen.random() < self.brick_centred:
            cy, cx = pts[int(gen.integers(len(pts)))] + gen.integers(-sh // 3, sh // 3 + 1, 2)
        else:
            cy, cx = gen.integers(0, H), gen.integers(0, W)
        y0 = int(np.clip(cy - sh // 2, 0, max(H - sh, 0)))
        x0 = int(np.clip(cx - sw // 2, 0, max(W - sw, 0)))
        img = np.zeros((sh, sw, 3), np.uint8)
        ids = np.zeros((sh, sw), np.uint16)
        win_i, win_d = s.image[y0:y0 + sh, x0:x0 + sw], s.ids[y0:y0 + sh, x0:x0 + sw]
        img[: win_i.shape[0], : win_i.shape[1]] = win_i
        ids[: win_d.shape[0], : win_d.shape[1]] = win_d
        img = cv2.resize(img, (cw, ch), interpolation=cv2.INTER_AREA if z < 1 else cv2.INTER_LINEAR)
        ids = cv2.resize(ids, (cw, ch), interpolation=cv2.INTER_NEAREST)
        k = int(gen.integers(4)) if ch == cw else 2 * int(gen.integers(2))
        img, ids = np.rot90(img, k), np.rot90(ids, k)
        if gen.random() < 0.5:
            img, ids = img[:, ::-1], ids[:, ::-1]
        return np.ascontiguousarray(img), np.ascontiguousarray(ids), s

    @staticmethod
    def _photometric(img: np.ndarray, gen: np.random.Generator) -> np.ndarray:
        x = img.astype(np.float32) / 255.0
        gain = gen.uniform(0.75, 1.25) * gen.uniform(0.97, 1.03, 3).astype(np.float32)
        x = (x - 0.5) * gen.uniform(0.8, 1.2) + 0.5 + gen.uniform(-0.06, 0.06)
        x = x * gain
        if gen.random() < 0.3:
            x = cv2.GaussianBlur(x, (0, 0), gen.uniform(0.4, 1.0))
        x = x + gen.normal(0.0, gen.uniform(0.0, 0.02), x.shape).astype(np.float32)
        return np.clip(x, 0.0, 1.0).transpose(2, 0, 1)

    def sample(self, gen: np.random.Generator, batch: int) -> DetBatch:
        """``batch`` crops with their targets."""
        parts = []
        for _ in range(int(batch)):
            img, ids, s = self._cut(gen)
            t = make_targets(ids, s.cls_of_id, self.n_classes, self.min_pixels)
            parts.append((self._photometric(img, gen),) + t)
        cols = list(zip(*parts))
        return DetBatch(*(np.stack(c) for c in cols))
