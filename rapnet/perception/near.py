"""The object held in front of the cameras: found by depth, located by ROI stereo.

The handover talk's trick, both ways round: an object held out to the robot is the thing
*nearest* the cameras, so it is found as the largest blob of disparities above the one of
``z_near[1]`` (a coarse full-frame disparity at reduced resolution), and then located by
matching only inside its box and only over the disparities of ``z_near``
(d = T*f/z), which leaves the tray and table behind it out of the search altogether.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from rapnet.errors import ShapeError
from rapnet.perception.geometry import Rig
from rapnet.perception.types import Detection, Status
from rapnet.roi import Box, disparity_search_range, match_roi
from rapnet.types import StereoCalibration, check_pair_images

__all__ = ["NearObjectDetector", "NearFix", "locate_near"]


def _refine_steps(config) -> list[dict]:
    """The refinement steps of a stereo config as plain mappings (preset override form)."""
    return [{"name": st.name, **dict(st.params)} for st in config.refine]


class NearObjectDetector:
    """A :class:`~rapnet.perception.types.Detector` of the largest object nearer than
    ``z_near[1]`` metres. It needs the right image of the frame too: call
    :meth:`set_right` before :meth:`detect` (a tracker calls ``detect`` with the left
    image alone).

    Args:
        calib: the rectified rig.
        z_near: (near, far) depths of a held object, metres.
        z_far: the farthest depth searched at all (the tray behind it), metres.
        method: stereo preset of the coarse full-frame disparity.
        scale: image scale of the coarse disparity (0.5: half resolution).
        min_area_px: least blob area (full-resolution pixels).
        density_window_px, min_density: a pixel belongs to a blob where at least this
            fraction of its window has a near disparity.
        ignore: optional ``ignore(points_cam (N, 3)) -> bool (N,)``: points to leave out,
            e.g. the robot's own arm (self-filtering).
        accept: optional ``accept(centre_cam (3,)) -> bool``: a blob whose centre it refuses
            is passed over for the next largest (e.g. one out of the arm's reach).
    """

    def __init__(self, calib: StereoCalibration, z_near=(0.12, 0.32), z_far: float = 0.6,
                 method: str = "census-sgm", scale: float = 0.5, min_area_px: int = 150,
                 density_window_px: int = 15, min_density: float = 0.35, ignore=None, accept=None) -> None:
        from rapnet.stereo import StereoMatcher

        self.calib, self.z_near, self.z_far = calib, tuple(z_near), float(z_far)
        self.rig = Rig.from_calibration(calib)
        self.scale, self.min_area_px = float(scale), int(min_area_px)
        self.density_window_px, self.min_density = int(density_window_px), float(min_density)
        self.ignore, self.accept = ignore, accept
        # no hole filling: a pixel the LR check drops must stay invalid, or the filled-in
        # disparities of the plain tray would make near blobs of their own
        cfg = StereoMatcher.from_preset(method).config
        keep = [r for r in _refine_steps(cfg) if r["name"] not in ("fill_holes", "border_fill")]
        self.matcher = StereoMatcher.from_preset(method, refine=keep)
        self._right: Optional[np.ndarray] = None
        self.last_disparity: Optional[np.ndarray] = None

    def set_right(self, right: np.ndarray) -> None:
        self._right = right

    def detect(self, image: np.ndarray, disparity: Optional[np.ndarray] = None) -> list[Detection]:
        if disparity is None:
            if self._right is None:
                raise ShapeError("NearObjectDetector needs the right image: call set_right(right) first")
            disparity = self.coarse_disparity(image, self._right)
        f, B = self.calib.focal_px, self.calib.baseline_m
        near = np.isfinite(disparity) & (disparity >= f * B / self.z_near[1])
        if self.ignore is not None and near.any():
            ys, xs = np.nonzero(near)
            drop = self.ignore(self.rig.backproject(xs, ys, disparity[ys, xs]))
            near[ys[drop], xs[drop]] = False
        near = near.astype(np.float32)
        # a held object is a dense patch of near disparities; stray mismatches (on a plain
        # tray, a repeating table texture) are sparse: keep what is dense over a window
        k = max(3, int(round(self.density_window_px)) | 1)
        near = (cv2.boxFilter(near, -1, (k, k)) >= self.min_density).astype(np.uint8)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(near, connectivity=8)
        if n <= 1:
            return []
        H, W = disparity.shape
        for k in 1 + np.argsort(-stats[1:, cv2.CC_STAT_AREA]):   # largest first
            if stats[k, cv2.CC_STAT_AREA] < self.min_area_px:
                break
            blob = lab == k
            if self.accept is not None:
                ys, xs = np.nonzero(blob & np.isfinite(disparity))
                if len(xs) == 0 or not self.accept(np.median(self.rig.backproject(xs, ys, disparity[ys, xs]), axis=0)):
                    continue
            x, y, w, h = (int(v) for v in stats[k, :4])
            border = x <= 0 or y <= 0 or x + w >= W or y + h >= H
            return [Detection(Box(x, y, w, h), "unknown", None, 1.0, blob,
                              Status.CUT_BY_BORDER if border else Status.OK,
                              "the object leaves the image" if border else "")]
        return []

    def coarse_disparity(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Full-frame disparity at ``scale`` over depths [z_near[0], z_far], upsampled to full size."""
        check_pair_images(left, right)
        s = self.scale
        small = self.calib.scaled(s) if s != 1.0 else self.calib
        L = cv2.resize(left, None, fx=s, fy=s, interpolation=cv2.INTER_AREA) if s != 1.0 else left
        R = cv2.resize(right, None, fx=s, fy=s, interpolation=cv2.INTER_AREA) if s != 1.0 else right
        d0, d1 = disparity_search_range(small, self.z_near[0], self.z_far, width=L.shape[1])
        d = self.matcher.compute(L, R, d0, d1).data
        if s != 1.0:
            d = cv2.resize(d, (left.shape[1], left.shape[0]), interpolation=cv2.INTER_NEAREST) / s
        self.last_disparity = d.astype(np.float32)
        return self.last_disparity


@dataclass
class NearFix:
    """Where the held object is: its centre in the camera frame (metres), the number of
    pixels it rests on and their depth spread (metres)."""

    centre_cam_m: np.ndarray
    pixels: int
    depth_spread_m: float


def locate_near(matcher, left: np.ndarray, right: np.ndarray, box: Box, calib: StereoCalibration,
                z_near=(0.12, 0.32), min_pixels: int = 30, ignore=None,
                max_spread_m: float = 0.03) -> Optional[NearFix]:
    """The centre of what lies inside ``box`` at depths ``z_near``, from ROI stereo over
    those depths' disparities only; None when too few pixels match, or when their depths
    spread (10-90 %) over more than ``max_spread_m`` (no compact object: mismatches).
    ``ignore`` as in :class:`NearObjectDetector` (points left out, e.g. the arm's own)."""
    H, W = left.shape[:2]
    x0, y0 = max(0, box.x), max(0, box.y)
    x1, y1 = min(W, box.x + box.w), min(H, box.y + box.h)
    if x1 - x0 < 3 or y1 - y0 < 3:
        return None
    d_min, d_max = disparity_search_range(calib, z_near[0], z_near[1], width=W)
    r = match_roi(matcher, left, right, Box(x0, y0, x1 - x0, y1 - y0), d_min, d_max)
    d = r.disparity.data[y0:y1, x0:x1]
    ok = np.isfinite(d) & (d > d_min + 0.5) & (d < d_max - 1.5)   # not pinned to the ends of the range
    if ok.sum() < min_pixels:
        return None
    ys, xs = np.nonzero(ok)
    pts = Rig.from_calibration(calib).backproject(xs + x0, ys + y0, d[ok])
    if ignore is not None:
        pts = pts[~ignore(pts)]
    if len(pts) < min_pixels:
        return None
    z = pts[:, 2]
    keep = np.abs(z - float(np.median(z))) < 0.02      # the object, not what shows past its edges
    if keep.sum() < min_pixels:
        return None
    pts, z = pts[keep], z[keep]
    spread = float(np.percentile(z, 90) - np.percentile(z, 10))
    if spread > max_spread_m:
        return None
    return NearFix(np.median(pts, axis=0), int(keep.sum()), spread)
