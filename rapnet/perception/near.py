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
from rapnet.perception.types import Detection, Status
from rapnet.roi import Box, disparity_search_range, match_roi
from rapnet.types import StereoCalibration, check_pair_images

__all__ = ["NearObjectDetector", "NearFix", "locate_near"]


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
    """

    def __init__(self, calib: StereoCalibration, z_near=(0.12, 0.32), z_far: float = 0.6,
                 method: str = "census-sgm", scale: float = 0.5, min_area_px: int = 150) -> None:
        from rapnet.stereo import StereoMatcher

        self.calib, self.z_near, self.z_far = calib, tuple(z_near), float(z_far)
        self.scale, self.min_area_px = float(scale), int(min_area_px)
        self.matcher = StereoMatcher.from_preset(method)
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
        near = cv2.morphologyEx(near.astype(np.uint8), cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
        n, lab, stats, _ = cv2.connectedComponentsWithStats(near, connectivity=8)
        if n <= 1:
            return []
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[k, cv2.CC_STAT_AREA] < self.min_area_px:
            return []
        x, y, w, h = (int(v) for v in stats[k, :4])
        H, W = disparity.shape
        border = x <= 0 or y <= 0 or x + w >= W or y + h >= H
        return [Detection(Box(x, y, w, h), "unknown", None, 1.0, lab == k,
                          Status.CUT_BY_BORDER if border else Status.OK,
                          "the object leaves the image" if border else "")]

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
                z_near=(0.12, 0.32), min_pixels: int = 30) -> Optional[NearFix]:
    """The centre of what lies inside ``box`` at depths ``z_near``, from ROI stereo over
    those depths' disparities only; None when too few pixels match."""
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
    f, B = calib.focal_px, calib.baseline_m
    cx, cy = calib.principal_point
    z = f * B / d[ok]
    zm = float(np.median(z))
    keep = np.abs(z - zm) < 0.02                   # the object, not what shows past its edges
    if keep.sum() < min_pixels:
        return None
    z, u, v = z[keep], xs[keep] + x0, ys[keep] + y0
    pts = np.stack([(u - cx) * z / f, (v - cy) * z / f, z], axis=1)
    return NearFix(np.median(pts, axis=0), int(keep.sum()), float(np.percentile(z, 90) - np.percentile(z, 10)))
