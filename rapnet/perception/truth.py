"""Ground truth of rendered bin scenes: each brick's top face, yaw and visible fraction.

A rendered sample (``rapnet render --family bin``) lists every object in
``objects.json`` with its body centre ``t_cam_m``, rotation ``R_cam`` (columns: the body
axes in the left camera frame; body x is the long side) and full size ``size_m``. The
*top face* of a brick is the face of its body box whose outward normal points most
nearly up (world up = the tray's body z axis in the camera frame); its centre is
``t + s * R[:, k] * size[k] / 2`` for that axis ``k`` and sign ``s``.

**Visible fraction of the top face**: the face's four corners are projected into the left
image and the polygon rasterised; the fraction is the share of its pixels whose instance
id in ``masks.png`` is the brick's own. Other bodies in front of the face (bricks on top,
the tray wall) lower it; a face cut by the image border counts the pixels outside as
hidden.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import cv2
import numpy as np

from rapnet.errors import DatasetError
from rapnet.perception.geometry import Rig
from rapnet.perception.localise import symmetry_rad, yaw_mod

__all__ = ["BrickTruth", "RenderedScene", "load_rendered_scene", "brick_truths", "object_under"]


@dataclass
class BrickTruth:
    """One brick's true top face (left camera frame, metres)."""

    id: int
    size: str            # '2x4' (short x long studs)
    colour: str
    centre_cam_m: np.ndarray
    long_axis_cam: np.ndarray
    footprint_m: tuple[float, float]
    thickness_m: float
    visible_fraction: float
    polygon_px: np.ndarray  # (4, 2)

    @property
    def yaw_cam_rad(self) -> float:
        return yaw_mod(math.atan2(self.long_axis_cam[1], self.long_axis_cam[0]), self.symmetry_rad)

    @property
    def symmetry_rad(self) -> float:
        return symmetry_rad(*self.footprint_m)


@dataclass
class RenderedScene:
    """A rendered sample folder read back: BGR views, instance ids, objects, rig."""

    path: Path
    left: np.ndarray
    right: np.ndarray
    masks: np.ndarray
    objects: list
    rig: Rig


def load_rendered_scene(path) -> RenderedScene:
    """Read ``left.png``, ``right.png``, ``masks.png``, ``objects.json`` and ``meta.json`` of a sample.

    Raises:
        DatasetError: a file is missing or unreadable.
    """
    p = Path(path)
    need = ("left.png", "right.png", "masks.png", "objects.json", "meta.json")
    missing = [f for f in need if not (p / f).is_file()]
    if missing:
        raise DatasetError(f"{p}: not a rendered bin sample (missing {', '.join(missing)}); "
                           "render one with `rapnet render --family bin`")
    imgs = [cv2.imread(str(p / f), cv2.IMREAD_UNCHANGED) for f in ("left.png", "right.png", "masks.png")]
    if any(i is None for i in imgs):
        raise DatasetError(f"{p}: an image could not be read")
    meta = json.loads((p / "meta.json").read_text())["rig"]
    rig = Rig(float(meta["focal_px"]), float(meta["baseline_m"]), float(meta["cx"]), float(meta["cy"]))
    return RenderedScene(p, imgs[0], imgs[1], imgs[2].astype(np.int32), json.loads((p / "objects.json").read_text()),
                         rig)


def _up(objects: list) -> np.ndarray:
    for name in ("tray", "table"):
        for o in objects:
            if o["class"] == name:
                return np.asarray(o["R_cam"], np.float64)[:, 2]
    return np.array([0.0, 0.0, -1.0])


def brick_truths(scene: RenderedScene) -> list[BrickTruth]:
    """Every brick of ``scene`` (class ``brick_*``) with its top face and visible fraction."""
    up = _up(scene.objects)
    H, W = scene.masks.shape
    out = []
    for o in scene.objects:
        if not str(o["class"]).startswith("brick_"):
            continue
        R, t, s = (np.asarray(o[k], np.float64) for k in ("R_cam", "t_cam_m", "size_m"))
        dots = R.T @ up
        k = int(np.argmax(np.abs(dots)))
        sign = 1.0 if dots[k] > 0 else -1.0
        centre = t + sign * R[:, k] * s[k] / 2
        i, j = [a for a in range(3) if a != k]
        if s[j] > s[i]:
            i, j = j, i
        corners = np.array([centre + a * R[:, i] * s[i] / 2 + b * R[:, j] * s[j] / 2
                            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        poly = scene.rig.project(corners)
        vis = _visible(poly, scene.masks, int(o["id"]), H, W)
        out.append(BrickTruth(int(o["id"]), str(o["class"])[len("brick_"):], str(o["colour"]), centre, R[:, i],
                              (float(s[i]), float(s[j])), float(s[k]), vis, poly))
    return out


def object_under(masks: np.ndarray, mask: np.ndarray) -> tuple[Optional[int], int]:
    """The instance id (of ``masks``, e.g. a scene's ``masks.png``) that at least half of the
    pixels of ``mask`` (bool, non-empty) show, and how many of them show it; (None, count of the
    most shown one) where no instance has half."""
    ids, cnt = np.unique(masks[mask], return_counts=True)
    i = int(np.argmax(cnt))
    return (int(ids[i]) if cnt[i] >= 0.5 * cnt.sum() else None), int(cnt[i])


def _visible(poly: np.ndarray, masks: np.ndarray, oid: int, H: int, W: int) -> float:
    pad = 4
    x0, y0 = np.floor(poly.min(0)).astype(int) - pad
    x1, y1 = np.ceil(poly.max(0)).astype(int) + pad
    canvas = np.zeros((y1 - y0 + 1, x1 - x0 + 1), np.uint8)
    cv2.fillPoly(canvas, [np.round((poly - [x0, y0]) * 16).astype(np.int32)], 1, shift=4)
    yy, xx = np.nonzero(canvas)
    if len(yy) == 0:
        return 0.0
    yy, xx = yy + y0, xx + x0
    inside = (xx >= 0) & (xx < W) & (yy >= 0) & (yy < H)
    own = np.zeros(len(yy), bool)
    own[inside] = masks[yy[inside], xx[inside]] == oid
    return float(own.mean())
