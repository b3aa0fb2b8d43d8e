"""Scene geometry from a disparity map: 3D points, robust planes, the tray and its floor.

Planes are ``n . p + c = 0`` in the left camera frame (metres) with the unit normal ``n``
pointing to the camera's side, so ``n . p + c`` is the height of ``p`` above the plane.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Optional

import cv2
import numpy as np

from rapnet.errors import ShapeError
from rapnet.perception.colour import PLASTIC_CHROMATICITY, chromaticity, same_plastic
from rapnet.types import StereoCalibration

__all__ = ["Rig", "Floor", "points_from_disparity", "fit_plane", "plane_height", "find_floor", "fill_holes",
           "plastic_quad", "TRAY_CHROMATICITY", "TRAY_FILL"]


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
        rectangle: the region is a quadrilateral, the rectangle of two opposite walls or the
            one the tray's plastic fills in the image (:func:`plastic_quad`), not a hull of runs
            (which a wall the disparity misses leaves a wedge or spreads over a table).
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
    rectangle: bool = False

    @property
    def exact(self) -> bool:
        """Whether heights above this floor are measurements (a known floor, or one from the table)."""
        return self.known or self.from_table


def _wall_runs(high: np.ndarray, height: np.ndarray, min_len: int) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """Long straight runs of high pixels: segments (K, 4) x0 y0 x1 y1 and their median heights (K,).

    Tray walls are long straight lines of high pixels whose tops lie at one height above
    the floor; speckles of a noisy disparity on a textured table are not, so a
    probabilistic Hough transform on ``high`` proposes the runs. None when fewer than two.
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
    return seg, med


def _one_height(seg: np.ndarray, med: np.ndarray, tol_m: float = 0.006) -> np.ndarray:
    """The runs whose median height is within ``tol_m`` of the length-weighted median of all."""
    lens = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
    order = np.argsort(med)
    cum = np.cumsum(lens[order])
    ref = med[order][np.searchsorted(cum, cum[-1] / 2)]
    return np.abs(med - ref) <= tol_m


def _on_plane(rig: Rig, uv: np.ndarray, plane: tuple[np.ndarray, float], h: np.ndarray) -> np.ndarray:
    """(N, 3) points where the rays of pixels ``uv`` (N, 2) meet the planes ``h`` (N,) metres above ``plane``."""
    n, c = plane
    ray = np.stack([(uv[:, 0] - rig.cx) / rig.focal_px, (uv[:, 1] - rig.cy) / rig.focal_px, np.ones(len(uv))], 1)
    return ray * ((np.asarray(h, np.float64) - c) / (ray @ n))[:, None]


class _Wall(NamedTuple):
    """Collinear runs at one height joined (:func:`_tray_rectangle`), on their tops' plane."""

    theta: float      # direction in the plane, radians mod pi
    offset: float     # position across that direction (m)
    lo: float         # extent along it (m)
    hi: float
    covered: float    # the runs' length, each weighted by how far it crosses the image's rows (m)
    height: float     # the runs' median height above the plane (m)
    upright: float    # covered / the runs' length


def _tray_rectangle(seg: np.ndarray, med: np.ndarray, plane: tuple[np.ndarray, float], rig: Rig,
                    angle_tol_deg: float = 8.0, join_m: float = 0.008,
                    width_m: tuple[float, float] = (0.06, 0.6), tol_m: float = 0.006,
                    gap_m: float = 0.03, chroma: Optional[np.ndarray] = None, chroma_tol: float = PLASTIC_CHROMATICITY,
                    max_pairs: int = 8, min_upright: float = 0.5) -> Optional[np.ndarray]:
    """The tray's outline (4, 2) int32 in the image from two opposite walls' runs, or None.

    A rectified rig matches vertical edges and hardly any horizontal ones: on a plain tray
    the walls across the image's rows often leave no runs at all, and a hull of what is
    left is a wedge or takes in a textured table. The tray is a rectangle, though: the
    runs are laid on their tops' plane (``med`` above ``plane``) and collinear runs at one
    height joined into walls. Two parallel walls at one height, ``width_m`` apart and
    overlapping along their length, span it; walls across them, where found, extend it to
    their line. A pair is scored by the shorter wall's covered length, each run weighted by
    how far it runs across the image's rows (pairs of walls less than ``min_upright`` across,
    near the rows' direction, are not matched well enough to count), and, with ``chroma``
    (the image's :func:`~rapnet.perception.colour.chromaticity`), by the share of the
    pixels between them that have each wall's plastic.
    """
    n = np.asarray(plane[0], np.float64)
    e1 = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    a = _on_plane(rig, seg[:, :2].astype(np.float64), plane, med)
    b = _on_plane(rig, seg[:, 2:].astype(np.float64), plane, med)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return None
    a2, b2 = np.stack([a @ e1, a @ e2], 1), np.stack([b @ e1, b @ e2], 1)
    d = b2 - a2
    length = np.linalg.norm(d, axis=1)
    # how well a run is matched: fully across the image's rows, hardly along them
    upright = np.abs(seg[:, 3] - seg[:, 1]) / np.maximum(1.0, np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]))
    theta = np.arctan2(d[:, 1], d[:, 0]) % np.pi
    tol = np.radians(angle_tol_deg)

    def angle(t0, t1):
        return np.abs((t0 - t1 + np.pi / 2) % np.pi - np.pi / 2)

    # join collinear runs at one height, each within ``gap_m`` of the rest, into walls
    walls, members, used = [], [], np.zeros(len(seg), bool)
    for i in np.argsort(-length):
        if used[i]:
            continue
        u = np.array([np.cos(theta[i]), np.sin(theta[i])])
        w = np.array([-u[1], u[0]])
        off = a2 @ w, b2 @ w
        cand = ~used & (angle(theta, theta[i]) < tol) & (np.abs(off[0] - a2[i] @ w) < join_m) & \
            (np.abs(off[1] - a2[i] @ w) < join_m) & (np.abs(med - med[i]) <= tol_m)
        lo, hi = np.minimum(a2 @ u, b2 @ u), np.maximum(a2 @ u, b2 @ u)
        same = np.zeros(len(seg), bool)
        same[i] = True
        while True:
            grow = cand & ~same & (lo <= hi[same].max() + gap_m) & (hi >= lo[same].min() - gap_m)
            if not grow.any():
                break
            same |= grow
        used |= same
        members.append(same)
        covered = float((length * upright)[same].sum())
        walls.append(_Wall(theta[i], float(np.median(np.concatenate([off[0][same], off[1][same]]))),
                           float(lo[same].min()), float(hi[same].max()), covered, float(np.median(med[same])),
                           covered / float(length[same].sum())))
    pairs = []  # (score, u, w, w0, w1, s0, s1, height, i, j)
    for i, wi in enumerate(walls):
        for j in range(i + 1, len(walls)):
            wj = walls[j]
            if angle(wi.theta, wj.theta) >= tol or abs(wi.height - wj.height) > tol_m or min(wi.upright, wj.upright) < min_upright:
                continue
            u = np.array([np.cos(wi.theta), np.sin(wi.theta)])
            w = np.array([-u[1], u[0]])
            # wj's offset and extent in wi's frame (its direction may be flipped)
            uj = np.array([np.cos(wj.theta), np.sin(wj.theta)])
            flip = 1.0 if uj @ u > 0 else -1.0
            wj_off = flip * wj.offset
            sep = abs(wj_off - wi.offset)
            lo_j, hi_j = sorted((flip * wj.lo, flip * wj.hi))
            overlap = min(wi.hi, hi_j) - max(wi.lo, lo_j)
            if not width_m[0] <= sep <= width_m[1] or overlap < 0.5 * min(wi.hi - wi.lo, hi_j - lo_j):
                continue
            pairs.append((min(wi.covered, wj.covered), u, w, min(wi.offset, wj_off), max(wi.offset, wj_off), min(wi.lo, lo_j),
                          max(wi.hi, hi_j), 0.5 * (wi.height + wj.height), i, j))
    if not pairs:
        return None

    def outline(pair):
        _, u, w, w0, w1, s0, s1, h, i, j = pair
        th = np.arctan2(u[1], u[0]) % np.pi
        for k, wk in enumerate(walls):  # walls across the pair, between them, beyond its ends: extend to them
            if k in (i, j) or abs(angle(wk.theta, th) - np.pi / 2) >= tol or abs(wk.height - h) > tol_m:
                continue
            uk = np.array([np.cos(wk.theta), np.sin(wk.theta)])
            ws = (uk @ w) * np.array([wk.lo, wk.hi])  # its extent across the pair, in the pair's frame
            pos = wk.offset * (np.array([-uk[1], uk[0]]) @ u)
            if min(ws.max(), w1) - max(ws.min(), w0) >= 0.5 * (w1 - w0):
                s0, s1 = min(s0, pos), max(s1, pos)
        corners2 = np.array([s0 * u + w0 * w, s1 * u + w0 * w, s1 * u + w1 * w, s0 * u + w1 * w])
        p3 = corners2[:, :1] * e1 + corners2[:, 1:] * e2 + (h - float(plane[1])) * n  # n . p + c = h
        return None if np.any(p3[:, 2] <= 0) else np.round(rig.project(p3)).astype(np.int32)

    pairs.sort(key=lambda q: -q[0])
    if chroma is None:
        return outline(pairs[0])
    # a tray is one plastic: its floor, seen between the walls past the bricks, has each wall's
    # chromaticity; a run on a table's texture beside a wall has the table's, and so has the
    # table between them
    H, W = chroma.shape[:2]
    t = np.linspace(0.0, 1.0, 16)[:, None]

    def colour(k):
        on = np.concatenate([np.hstack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)]) for x0, y0, x1, y1 in seg[members[k]]])
        on = np.round(on).astype(int)
        on = on[(on[:, 0] >= 0) & (on[:, 0] < W) & (on[:, 1] >= 0) & (on[:, 1] < H)]
        return np.median(chroma[on[:, 1], on[:, 0]], axis=0) if len(on) else None

    best, best_score = None, 0.0
    for pair in pairs[:max_pairs]:
        quad = outline(pair)
        refs = [colour(k) for k in pair[8:]]
        if quad is None or any(r is None for r in refs):
            continue
        inside = np.zeros((H, W), np.uint8)
        cv2.fillConvexPoly(inside, quad, 1)
        floor = chroma[::4, ::4][inside[::4, ::4].astype(bool)]
        if not len(floor):
            continue
        plastic = min(float(same_plastic(floor, r, chroma_tol).mean()) for r in refs)
        score = pair[0] * (0.1 + plastic)
        if score > best_score:
            best, best_score = quad, score
    return best


def _tray_walls(high: np.ndarray, height: np.ndarray, min_len: int, plane: tuple[np.ndarray, float], rig: Rig,
                tol_m: float = 0.006, chroma: Optional[np.ndarray] = None) -> tuple[Optional[np.ndarray], bool]:
    """The tray's outline (K, 2) int32 in the image (or None), and whether it is a rectangle.

    The rectangle of two opposite walls (:func:`_tray_rectangle`; ``plane`` is the plane
    ``height`` is measured from, ``chroma`` chooses among candidates) where there are two;
    otherwise, with ``chroma``, the hull of one wall's plastic (:func:`_plastic_hull`); and
    last the convex hull of the runs at one height (:func:`_wall_runs`, :func:`_one_height`).
    """
    runs = _wall_runs(high, height, min_len)
    if runs is None:
        return None, False
    seg, med = runs
    rect = _tray_rectangle(seg, med, plane, rig, tol_m=tol_m, chroma=chroma)
    if rect is not None and cv2.contourArea(rect) > 4 * min_len * min_len:
        return rect, True
    if chroma is not None:
        plastic = _plastic_hull(seg, chroma, min_len)
        if plastic is not None:
            return plastic, False
    keep = _one_height(seg, med, tol_m)
    if keep.sum() < 2:
        return None, False
    hull = cv2.convexHull(seg[keep].reshape(-1, 2).astype(np.int32))
    return (hull if cv2.contourArea(hull) > 4 * min_len * min_len else None), False


#: A plain tray's plastic, lit or in shade, within this chromaticity of its commonest colour: wider
#: than :data:`~rapnet.perception.colour.PLASTIC_CHROMATICITY`, as a brightly lit rim's channels
#: clip at white and drift further than shade moves them.
TRAY_CHROMATICITY = 0.05

#: A :func:`plastic_quad` whose plastic fills its quadrilateral (and lies in it) at least this well
#: is the tray.
TRAY_FILL = 0.85


def plastic_quad(image: np.ndarray, colours: int = 6, min_share: float = 0.05, max_share: float = 0.6,
                 tol: float = TRAY_CHROMATICITY, scale: int = 2) -> tuple[Optional[np.ndarray], float]:
    """The quadrilateral (4, 2) int32 that a plain tray's plastic fills in the image, and how well.

    A plain tray is one plastic, its floor and its walls' tops and inner faces: lit or in
    shade, its pixels keep their chromaticity. Its outline in the image does not depend on
    a disparity, which a plain floor and walls along the image's rows leave to guesses
    (and a table's texture fills with runs at the walls' height). Each of the image's
    ``colours`` commonest chromaticities (in bins of 0.02; dark pixels, whose chromaticity
    is noise, left out) is taken as a plastic; its largest connected areas, holes filled
    (the bricks on a floor inside walls of its plastic), are fitted with a quadrilateral
    (their hull simplified to four corners, or its minimum-area rectangle). The score is
    the share of the quadrilateral the area fills times the share of the area inside it: 1
    for a tray seen whole, less for a table's patch of one colour, which is no
    quadrilateral. Areas that reach the image's border (a table's stripe is a filled
    quadrilateral too) and hulls covering less than ``min_share`` or more than ``max_share``
    of the image are no tray: the tray must be seen whole. Worked at 1/``scale`` of the
    resolution.

    Returns (None, 0.0) when no colour's area qualifies.
    """
    if image.ndim != 3 or image.shape[2] != 3:
        raise ShapeError(f"plastic_quad needs a BGR image (H, W, 3), got shape {image.shape}")
    small = np.ascontiguousarray(image[::scale, ::scale])
    H, W = small.shape[:2]
    ch = chromaticity(small)
    lit = small.astype(np.float32).sum(axis=-1) > 60
    q = np.round(ch[..., :2] / 0.02).astype(np.int32)
    key = q[..., 0] * 100 + q[..., 1]
    keys, counts = np.unique(key[lit], return_counts=True)
    best, best_score = None, 0.0
    for k in keys[np.argsort(-counts)][:colours]:
        ref = np.median(ch[lit & (key == k)], axis=0)
        plastic = (same_plastic(ch, ref, tol) & lit).astype(np.uint8)
        plastic = cv2.morphologyEx(plastic, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        _, labels, stats, _ = cv2.connectedComponentsWithStats(plastic, connectivity=8)
        for c in np.argsort(-stats[1:, cv2.CC_STAT_AREA])[:3] + 1:
            if stats[c, cv2.CC_STAT_AREA] < 0.3 * min_share * H * W:
                break
            x, y, w, h = stats[c, :4]
            if x == 0 or y == 0 or x + w == W or y + h == H:  # cut by the image's border: a table's band
                continue
            area = fill_holes(labels == c)
            hull = cv2.convexHull(np.argwhere(area)[:, ::-1].astype(np.int32))
            if not min_share * H * W <= cv2.contourArea(hull) <= max_share * H * W:
                continue
            quad = cv2.approxPolyDP(hull, 0.02 * cv2.arcLength(hull, True), True).reshape(-1, 2)
            if len(quad) != 4:
                quad = cv2.boxPoints(cv2.minAreaRect(hull))
            quad = np.round(quad).astype(np.int32)
            filled = np.zeros((H, W), np.uint8)
            cv2.fillConvexPoly(filled, quad, 1)
            both = float((area & filled.astype(bool)).sum())
            score = both / max(1.0, float(filled.sum())) * both / max(1.0, float(area.sum()))
            if score > best_score:
                best, best_score = quad, score
    if best is None:
        return None, 0.0
    return best * scale, best_score


def _plastic_hull(seg: np.ndarray, chroma: np.ndarray, min_len: int, tries: int = 5, max_share: float = 0.6,
                  min_fill: float = 0.3) -> Optional[np.ndarray]:
    """The convex hull (K, 2) int32 of the tray's plastic that a wall run shows, or None.

    Where the disparity shows a single wall, no rectangle can be spanned, and the runs'
    hull holds that wall and whatever runs a table's texture made. The tray is one
    plastic, though: the pixels of a run's chromaticity that connect to it are, for a
    wall, the tray's walls and its floor between the bricks. Of the ``tries`` runs that
    cross the image's rows furthest, the largest such hull is taken that covers at most
    ``max_share`` of the image (not a table of one colour) and that its plastic fills by
    ``min_fill`` at least (not a thin run of colour).
    """
    H, W = chroma.shape[:2]
    best, best_area = None, 0.0
    for i in np.argsort(-np.abs(seg[:, 3] - seg[:, 1]))[:tries]:
        x0, y0, x1, y1 = (int(v) for v in seg[i])
        line = np.zeros((H, W), np.uint8)
        cv2.line(line, (x0, y0), (x1, y1), 1, 3)
        on = line.astype(bool)
        ref = np.median(chroma[on], axis=0)
        plastic = same_plastic(chroma, ref).astype(np.uint8)
        plastic = cv2.morphologyEx(plastic, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        _, labels = cv2.connectedComponents(plastic, connectivity=8)
        ks = np.unique(labels[on & (plastic > 0)])
        ks = ks[ks > 0]
        if not len(ks):
            continue
        part = np.isin(labels, ks)
        hull = cv2.convexHull(np.argwhere(part)[:, ::-1].astype(np.int32))
        area = cv2.contourArea(hull)
        if 4 * min_len * min_len < area <= max_share * H * W and part.sum() >= min_fill * area and area > best_area:
            best, best_area = hull, area
    return best


def find_floor(disp: np.ndarray, rig: Rig, wall_height_m: float = 0.018, step: int = 3,
               invalid_left_px: int = 0, tray_floor_m: Optional[float] = None,
               image: Optional[np.ndarray] = None) -> Optional[Floor]:
    """The tray (its walls: long straight runs well above the dominant plane) and floor.

    With ``image``, the tray's outline is first the quadrilateral its plastic fills
    (:func:`plastic_quad`, where it scores :data:`TRAY_FILL` or more). Otherwise it is the
    rectangle of two opposite walls where the runs show two, else (with ``image``) the hull of
    one wall's plastic, else the convex hull of the runs at one height (:func:`_tray_walls`;
    ``Floor.rectangle`` says whether it is a quadrilateral).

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
        image: optional BGR left view; a plain tray's plastic gives its outline, and its
            colours choose among candidate pairs of walls (the tray's floor is the walls'
            plastic) and give one wall's tray its outline.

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
    hull, fill = (None, 0.0) if image is None else plastic_quad(image)
    rectangle = hull is not None and fill >= TRAY_FILL
    if not rectangle:
        chroma = None if image is None else chromaticity(image)
        hull, rectangle = _tray_walls(high, hmed, max(12, int(0.15 * min(H, W))), first[:2], rig, chroma=chroma)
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
    return Floor(plane, region, plane_height(pts, plane).astype(np.float32), tray_found, from_table=from_table,
                 rectangle=tray_found and rectangle)
