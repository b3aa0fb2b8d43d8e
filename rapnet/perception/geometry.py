"""Scene geometry from a disparity map: 3D points, robust planes, the tray and its floor.

Planes are ``n . p + c = 0`` in the left camera frame (metres) with the unit normal ``n``
pointing to the camera's side, so ``n . p + c`` is the height of ``p`` above the plane.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from rapnet.types import StereoCalibration

__all__ = ["Rig", "Floor", "points_from_disparity", "fit_plane", "plane_height", "find_floor", "fill_holes"]


@dataclass(frozen=True)
class Rig:
    """What localisation needs of a rectified calibration: f, B (metres) and (cx, cy) in pixels."""

    focal_px: float
    baseline_m: float
    cx: float
    cy: float

    @classmethod
    def from_calibration(cls, calib: StereoCalibration) -> "Rig":
        cx, cy = calib.principal_point
        return cls(calib.focal_px, calib.baseline_m, cx, cy)

    @property
    def fb(self) -> float:
        return self.focal_px * self.baseline_m

    def backproject(self, u, v, d) -> np.ndarray:
        """(N, 3) camera-frame points (metres) of pixels (u, v) with disparities d (px > 0)."""
        z = self.fb / np.asarray(d, np.float64)
        return np.stack([(np.asarray(u, np.float64) - self.cx) * z / self.focal_px,
                         (np.asarray(v, np.float64) - self.cy) * z / self.focal_px, z], axis=-1)

    def project(self, p: np.ndarray) -> np.ndarray:
        """(N, 2) pixels of (N, 3) camera-frame points."""
        p = np.atleast_2d(p)
        return np.stack([self.focal_px * p[:, 0] / p[:, 2] + self.cx, self.focal_px * p[:, 1] / p[:, 2] + self.cy], 1)


def points_from_disparity(disp: np.ndarray, rig: Rig) -> np.ndarray:
    """(H, W, 3) float64 points of a disparity map; NaN where d is invalid or <= 0."""
    H, W = disp.shape
    v, u = np.mgrid[0:H, 0:W]
    d = np.where(np.isfinite(disp) & (disp > 0), disp, np.nan)
    return rig.backproject(u, v, d)


def fit_plane(points: np.ndarray, threshold_m: float = 0.002, iters: int = 200,
              seed: int = 0) -> Optional[tuple[np.ndarray, float, np.ndarray]]:
    """RANSAC plane of (N, 3) points, refined by least squares on its inliers.

    Returns:
        (n (3,), c, inlier mask (N,)) with ``n`` towards the camera (c > 0), or None for
        fewer than 3 points.
    """
    pts = np.asarray(points, np.float64)
    pts = pts[np.all(np.isfinite(pts), axis=1)] if pts.ndim == 2 else pts
    if len(pts) < 3:
        return None
    rng = np.random.default_rng(seed)
    best, best_n = None, -1
    for _ in range(iters):
        a, b, c = pts[rng.choice(len(pts), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            continue
        n /= norm
        inl = np.abs(pts @ n - n @ a) < threshold_m
        k = int(inl.sum())
        if k > best_n:
            best, best_n = inl, k
    if best is None:
        return None
    for _ in range(2):  # least squares on the inliers, then re-select them
        q = pts[best]
        centre = q.mean(axis=0)
        n = np.linalg.svd(q - centre, full_matrices=False)[2][2]
        c = -float(n @ centre)
        if c < 0:
            n, c = -n, -c
        best = np.abs(pts @ n + c) < threshold_m
        if best.sum() < 3:
            break
    return n, c, best


def plane_height(points: np.ndarray, plane: tuple[np.ndarray, float]) -> np.ndarray:
    """Signed height (metres) of points (..., 3) above ``plane`` = (n, c)."""
    n, c = plane
    return points @ n + c


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` with every hole inside its outer contours filled."""
    m = mask.astype(np.uint8)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = np.zeros_like(m)
    cv2.drawContours(out, contours, -1, 1, thickness=cv2.FILLED)
    return out.astype(bool)


@dataclass
class Floor:
    """The tray floor and the region inside the tray.

    Attributes:
        plane: (n, c) of the floor in the camera frame.
        region: bool (H, W), pixels inside the tray (the whole image when no walls were found).
        height: float32 (H, W) metres above the floor (NaN without disparity).
        tray_found: whether tray walls bounded the region.
    """

    plane: tuple
    region: np.ndarray
    height: np.ndarray
    tray_found: bool


def find_floor(disp: np.ndarray, rig: Rig, wall_height_m: float = 0.018, step: int = 3) -> Optional[Floor]:
    """The tray (its walls: the largest connected blob well above the dominant plane, and its convex hull) and floor.

    Returns None when fewer than 100 pixels have a disparity.
    """
    pts = points_from_disparity(disp, rig)
    sub = pts[::step, ::step].reshape(-1, 3)
    sub = sub[np.all(np.isfinite(sub), axis=1)]
    if len(sub) < 100:
        return None
    first = fit_plane(sub, 0.003)
    if first is None:
        return None
    h1 = plane_height(pts, first[:2])
    high = np.nan_to_num(h1, nan=0.0) > wall_height_m
    region, tray_found = np.ones(disp.shape, bool), False
    closed = cv2.morphologyEx(high.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((15, 15), np.uint8))
    n_lab, lab, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8)
    if n_lab > 1:
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        ring = (lab == k) & high
        hull = cv2.convexHull(np.argwhere(ring)[:, ::-1].astype(np.int32))
        filled = np.zeros(ring.shape, np.uint8)
        cv2.fillConvexPoly(filled, hull, 1)
        perimeter = cv2.arcLength(hull, True)
        if filled.sum() > 3 * ring.sum() and perimeter > 0:  # a ring around a floor, not a slab
            # the walls' width in the image: the ring's pixels along the hull's outline
            width = int(np.clip(np.ceil(ring.sum() / perimeter), 2, 60))
            kern = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * width + 5,) * 2)
            region = cv2.erode(filled, kern).astype(bool)
            tray_found = bool(region.any())
            if not tray_found:
                region = np.ones(disp.shape, bool)
    inside = pts[::step, ::step][region[::step, ::step]].reshape(-1, 3)
    floor = fit_plane(inside, 0.002) if tray_found else None
    if floor is None:
        floor = first
    plane = floor[:2]
    return Floor(plane, region, plane_height(pts, plane).astype(np.float32), tray_found)
