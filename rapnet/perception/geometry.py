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
        known: the plane and region are given (a cell's tray), not estimated.
        from_table: the plane is the well-matched surface around the tray raised by the
            floor's known thickness (:func:`find_floor` with ``tray_floor_m``): sound enough
            to measure heights against as a known floor's.
        inside: optional bool (H, W), the pixels that see into the tray up to its walls' tops
            (``region`` and the walls' inner faces; a known tray's
            :meth:`~rapnet.perception.workspace.Workspace.inside`): where a brick standing
            against a wall shows, beyond ``region``.
    """

    plane: tuple
    region: np.ndarray
    height: np.ndarray
    tray_found: bool
    known: bool = False
    from_table: bool = False
    inside: Optional[np.ndarray] = None

    @property
    def exact(self) -> bool:
        """Whether heights above this floor are measurements (a known floor, or one from the table)."""
        return self.known or self.from_table


def _tray_walls(high: np.ndarray, height: np.ndarray, min_len: int, tol_m: float = 0.006) -> Optional[np.ndarray]:
    """The convex hull (K, 2) int32 of the tray walls' long straight runs of high pixels, or None.

    Tray walls are long straight lines of high pixels whose tops lie at one height above
    the floor; speckles of a noisy disparity on a textured table are neither, so a
    probabilistic Hough transform on ``high`` proposes runs and only those whose median
    height is within ``tol_m`` of the length-weighted median of all runs are kept.
    """
    seg = cv2.HoughLinesP(high.astype(np.uint8), 1, np.pi / 180, threshold=max(10, min_len // 2),
                          minLineLength=min_len, maxLineGap=max(4, min_len // 8))
    if seg is None or len(seg) < 2:
        return None
    seg = seg.reshape(-1, 4)
    lens = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
    med = np.empty(len(seg))
    for i, (x0, y0, x1, y1) in enumerate(seg):
        t = np.linspace(0.0, 1.0, max(2, int(lens[i])))
        med[i] = np.median(height[np.round(y0 + t * (y1 - y0)).astype(int), np.round(x0 + t * (x1 - x0)).astype(int)])
    order = np.argsort(med)
    cum = np.cumsum(lens[order])
    ref = med[order][np.searchsorted(cum, cum[-1] / 2)]
    seg = seg[np.abs(med - ref) <= tol_m]
    if len(seg) < 2:
        return None
    hull = cv2.convexHull(seg.reshape(-1, 2).astype(np.int32))
    return hull if cv2.contourArea(hull) > 4 * min_len * min_len else None


def find_floor(disp: np.ndarray, rig: Rig, wall_height_m: float = 0.018, step: int = 3,
               invalid_left_px: int = 0, tray_floor_m: Optional[float] = None) -> Optional[Floor]:
    """The tray (its walls: long straight runs well above the dominant plane, and their convex hull) and floor.

    Args:
        disp: float32 (H, W) disparity of the left view (NaN invalid).
        rig: the rectified rig.
        wall_height_m: pixels this far above the dominant plane may be tray walls.
        step: subsampling of the plane fits.
        invalid_left_px: the left columns that no right pixel sees (at most ``d_max``); their
            disparities are guesses of the optimiser and never make walls.
        tray_floor_m: the tray floor's height above the surface the tray stands on. When
            given and the tray is found, the floor is that surface's plane (fitted outside
            the tray, where a table's texture gives sound disparities) raised by it: a
            plain tray floor has no texture to match, so its own disparities are guesses.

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
    hmed = cv2.medianBlur(np.nan_to_num(h1, nan=0.0).astype(np.float32), 5)
    high = hmed > wall_height_m
    high[:, :max(0, int(invalid_left_px))] = False
    region, tray_found = np.ones(disp.shape, bool), False
    H, W = disp.shape
    hull = _tray_walls(high, hmed, max(12, int(0.15 * min(H, W))))
    if hull is not None:
        filled = np.zeros(high.shape, np.uint8)
        cv2.fillConvexPoly(filled, hull, 1)
        # wall pixels: high ones near the hull's outline (a plain floor's guessed heights inside do not count)
        inner = cv2.erode(filled, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (61, 61)))
        ring = high & filled.astype(bool) & ~inner.astype(bool)
        perimeter = cv2.arcLength(hull, True)
        if filled.sum() > 2 * ring.sum() and perimeter > 0:  # a ring around a floor, not a slab
            # the walls' width in the image: the ring's pixels along the hull's outline
            width = int(np.clip(np.ceil(ring.sum() / perimeter), 2, 60))
            kern = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * width + 5,) * 2)
            region = cv2.erode(filled, kern).astype(bool)
            tray_found = bool(region.any())
            if not tray_found:
                region = np.ones(disp.shape, bool)
    floor, from_table = None, False
    if tray_found and tray_floor_m is not None:
        out = ~cv2.dilate(filled, np.ones((15, 15), np.uint8)).astype(bool)
        out[:, :max(0, int(invalid_left_px))] = False
        table = fit_plane(pts[::step, ::step][out[::step, ::step]].reshape(-1, 3), 0.002)
        if table is not None and table[2].sum() > 200:
            floor, from_table = (table[0], table[1] - float(tray_floor_m), None), True
    if floor is None and tray_found:
        floor = fit_plane(pts[::step, ::step][region[::step, ::step]].reshape(-1, 3), 0.002)
    if floor is None:
        floor = first
    plane = floor[:2]
    return Floor(plane, region, plane_height(pts, plane).astype(np.float32), tray_found, from_table=from_table)
