"""Detection by colour and shape: bricks as blobs of one plastic colour above the tray floor.

1. The tray and its floor come from the disparity (:func:`rapnet.perception.geometry.find_floor`).
   On a plain floor (one chroma over the middle of the tray) a textureless floor's
   disparities are guesses, so candidates are the pixels not of the floor's chroma inside
   the floor's convex area; on a textured floor, the pixels at least ``min_height_mm``
   above it. Either way a blob's median height above the floor must reach
   ``min_height_mm`` (floor texture, shadows and the table are not bricks). Over a known
   tray, a blob of the floor grows into the pixels of its colour over the walls' inner faces
   (a brick standing against a wall; the faces themselves are the floor's plastic in shade).
2. Each candidate pixel takes its colour by Mahalanobis distance in Lab
   (:mod:`rapnet.perception.colour`); each colour's pixels are opened and split into
   connected blobs.
3. Touching bricks of one colour are cut where the height above the floor steps by more
   than ``step_mm`` between neighbours (a brick on a brick, or two at different heights;
   where the detector has a recheck, the step must show in the blob's finer heights too),
   and a blob whose outline is far from a rectangle is cut by a watershed on its distance
   transform (two bricks side by side).
   A blob of a known colour that the detection disparity puts on the floor is rechecked
   with finer (ROI) heights, against ``recheck_height_mm``.
4. Blobs mostly without a known colour become ``unknown_colour`` detections.
5. On a plain floor, bricks of the floor's own colour are found by their outlines: groups of
   strong Lab gradients (``floor_edge``), each as its convex hull, kept where the finer heights
   lift it. A hull larger than the largest brick can look at the nearest reachable depth is
   several bricks joined by a line on the floor (the foot of a wall): the areas its closed
   outlines enclose are taken instead.

Without a disparity (no rectified calibration) the whole image is searched by colour
alone.
"""

from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

import cv2
import numpy as np

from rapnet.perception.colour import (balanced_lab, chromaticity, classify_pixels, clipped_channels, palette_gains,
                                      same_plastic, to_lab)
from rapnet.perception.config import PerceptionConfig
from rapnet.perception.geometry import Floor, fill_holes
from rapnet.perception.types import Detection, Status
from rapnet.roi import Box

__all__ = ["ColourShapeDetector", "blob_box", "largest_brick_px", "nearest_colour", "MAX_HEIGHT_WALLS"]

#: Heights above this many tray-wall heights are a matcher's guesses, not objects in the tray.
MAX_HEIGHT_WALLS = 3.0
#: How much darker and lighter (CIE L*) than a plain floor a pixel of its chroma may be and
#: still be floor (see ``ColourShapeDetector._floor_model``).
FLOOR_DARKER, FLOOR_LIGHTER = 40.0, 20.0

#: A blob whose median Lab lightness is below this (about 11 of 255 in every channel) is unlit,
#: a deep shadow: it shows no colour to tell, black plastic included (lit, it reads L 10-35).
UNLIT_L = 3.0
#: A plain floor that bricks cut into at most this many large pieces still counts as plain
#: (see ``ColourShapeDetector._floor_model``).
CROWDED_FLOOR_PIECES = 6
#: A floor-coloured piece this fraction of the largest is floor, where its heights agree with the
#: largest piece's at least half as often as the largest piece's own do (see :func:`_floor_hull`).
SMALL_FLOOR_PIECE = 0.02
#: On a known plain floor a blob this far (Lab a*, b*) from the floor's chroma is an object even
#: where stereo cannot lift it (see ``ColourShapeDetector._unlike_floor``).
FLOOR_CHROMA_APART = 20.0


def largest_brick_px(config: PerceptionConfig, focal_px: float) -> int:
    """Pixels the largest of ``config.sizes`` can cover in a view of focal length ``focal_px``:
    its whole box (sides in view), at the nearest reachable depth, half as much again for the
    slant of a brick at the edge of the view and for the outline's blur."""
    from rapnet.perception.localise import brick_faces

    long_m, short_m, thick_m = max((f for s in config.sizes for f in brick_faces(s)), key=lambda f: f[0] * f[1])
    scale = focal_px / float(config.z_range_m[0])
    return int(math.ceil(1.5 * (long_m + thick_m) * (short_m + thick_m) * scale * scale))


def blob_box(mask: np.ndarray) -> Box:
    ys, xs = np.nonzero(mask)
    return Box(int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1))


def _components(mask: np.ndarray, min_area: int) -> list[np.ndarray]:
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=4)
    return [lab == k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= min_area]


def _plausible(h: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """bool: heights above the floor an object in the tray can have (finite, no further below the
    floor than ``min_height_mm``, at most ``MAX_HEIGHT_WALLS`` wall heights above it); the
    rest are a matcher's guesses on a textureless surface."""
    lo = cfg.mm("min_height_mm")
    with np.errstate(invalid="ignore"):
        return np.isfinite(h) & (h > -lo) & (h < MAX_HEIGHT_WALLS * cfg.mm("wall_height_mm"))


def _split_steps(blob: np.ndarray, height: Optional[np.ndarray], step_m: float,
                 cfg: Optional[PerceptionConfig] = None) -> np.ndarray:
    """``blob`` without its inner pixels at a height step (difference > step_m two pixels apart,
    median-filtered); implausible heights (``cfg`` given, :func:`_plausible`) make no steps."""
    if height is None:
        return blob
    valid = np.isfinite(height) if cfg is None else _plausible(height, cfg)
    h = np.where(blob & valid, height, np.nan).astype(np.float32)
    # a 5 x 5 median first: the detection disparity's speckles are not steps
    # (pixels of the blob without a plausible height take its median: they make no steps)
    fill = float(np.nanmedian(h)) if np.isfinite(h).any() else 0.0
    hf = cv2.medianBlur(np.where(blob & ~np.isfinite(h), fill, np.nan_to_num(h, nan=0.0)).astype(np.float32), 5)
    gx = np.abs(hf[:, 2:] - hf[:, :-2])
    gy = np.abs(hf[2:, :] - hf[:-2, :])
    edge = np.zeros(blob.shape, bool)
    edge[:, 1:-1] |= gx > step_m
    edge[1:-1, :] |= gy > step_m
    inner = cv2.erode(blob.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    known = np.isfinite(h)
    edge &= inner & known
    edge = cv2.dilate(edge.astype(np.uint8), np.ones((2, 2), np.uint8)).astype(bool)
    return blob & ~edge


def _regrow(blob: np.ndarray, cut: np.ndarray, min_area: int) -> list[np.ndarray]:
    """The pieces of ``cut`` (``blob`` minus its step pixels) grown back over the step pixels."""
    n, lab = cv2.connectedComponents(cut.astype(np.uint8), connectivity=4)
    if n <= 2:
        return [blob] if blob.sum() >= min_area else []
    lab = lab.astype(np.int32)
    for _ in range(4):  # each step pixel joins a neighbouring piece
        grown = cv2.dilate(lab.astype(np.float32), np.ones((3, 3), np.uint8)).astype(np.int32)
        free = blob & (lab == 0)
        lab[free] = grown[free]
    return [p for p in (lab == k for k in range(1, n)) if p.sum() >= min_area]


def _fill(mask: np.ndarray) -> float:
    """How well ``mask`` fills its minimum-area rectangle (1 for a rectangle)."""
    pts = np.argwhere(mask)[:, ::-1].astype(np.float32)
    (_, (w, h), _) = cv2.minAreaRect(pts)
    return float(mask.sum()) / max(w * h, 1.0)


def _corner_cut(blob: np.ndarray, min_area: int, min_fill: float = 0.82, reach: int = 6) -> list[np.ndarray]:
    """A blob of two bricks side by side at an angle (an L, a T), cut at its deepest concave corner.

    At that corner the outline turns inwards between two edges, one of each brick; a cut
    through it along either edge's line separates them. The cut whose pieces fill their
    rectangles best is taken, where every piece fills its own by ``min_fill``; otherwise
    the blob stays whole (a brick partly hidden by another is not two bricks).
    """
    contours, _ = cv2.findContours(blob.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    c = max(contours, key=len)
    if len(c) < 4 * reach:
        return [blob]
    hull = cv2.convexHull(c, returnPoints=False)
    try:
        defects = cv2.convexityDefects(c, hull)
    except cv2.error:  # a self-touching outline
        return [blob]
    if defects is None or not len(defects):
        return [blob]
    defects = np.asarray(defects).reshape(-1, 4)   # start, end, farthest point, depth * 256
    k = int(np.argmax(defects[:, 3]))
    if defects[k, 3] / 256.0 < 3.0:
        return [blob]
    pts = c.reshape(-1, 2).astype(np.float64)
    i = int(defects[k, 2])
    corner = pts[i]
    H, W = blob.shape
    best, best_fill = [blob], 0.0
    for side in (-1, 1):   # the two edges that meet at the corner: lines fitted to their outline
        edge = pts[[(i + side * (2 + t)) % len(pts) for t in range(reach)]].astype(np.float32)
        d = cv2.fitLine(edge, cv2.DIST_L2, 0, 0.01, 0.01).ravel()[:2].astype(np.float64)
        a, b = corner - (H + W) * d, corner + (H + W) * d
        cut = np.zeros((H, W), np.uint8)
        cv2.line(cut, tuple(int(round(v)) for v in a), tuple(int(round(v)) for v in b), 1, 1)
        pieces = _regrow(blob, blob & ~cut.astype(bool), min_area)
        if len(pieces) < 2:
            continue
        fills = [_fill(p) for p in pieces]
        if min(fills) >= min_fill and np.mean(fills) > best_fill:
            best, best_fill = pieces, float(np.mean(fills))
    return best


def _split_shape(blob: np.ndarray, min_area: int) -> list[np.ndarray]:
    """A blob that fills its minimum-area rectangle poorly, cut by :func:`_watershed_cut`."""
    if _fill(blob) >= 0.82 or blob.sum() < 2 * min_area:
        return [blob]
    return _watershed_cut(blob, min_area)


def _watershed_cut(blob: np.ndarray, min_area: int) -> list[np.ndarray]:
    """``blob`` cut by a distance-transform watershed, or where that finds one centre (two bricks
    of one width side by side at an angle), at its deepest concave corner (:func:`_corner_cut`);
    pieces of at least ``min_area`` pixels, or the blob whole."""
    dist = cv2.distanceTransform(blob.astype(np.uint8), cv2.DIST_L2, 3)
    peaks = (dist >= 0.6 * dist.max()).astype(np.uint8)
    n, markers = cv2.connectedComponents(peaks)
    if n <= 2:
        return _corner_cut(blob, min_area)
    markers = markers.astype(np.int32)
    markers[~blob] = n  # background marker
    img = cv2.cvtColor((255 * blob).astype(np.uint8), cv2.COLOR_GRAY2BGR)
    cv2.watershed(img, markers)
    parts = [(markers == k) & blob for k in range(1, n)]
    return [p for p in parts if p.sum() >= min_area] or [blob]


def _hull(mask: np.ndarray) -> np.ndarray:
    """The convex hull of ``mask``'s pixels, filled (bool)."""
    img = np.zeros(mask.shape, np.uint8)
    cv2.fillConvexPoly(img, cv2.convexHull(np.argwhere(mask)[:, ::-1].astype(np.int32)), 1)
    return img.astype(bool)


def split_pieces(blob: np.ndarray, min_area: int, strip_px: int = 5) -> list[np.ndarray]:
    """``blob`` (bool) less its thin strips (opened over ``strip_px``), in the pieces that leaves
    or, where it leaves one, cut as :func:`_split_shape` cuts whatever its fill; each piece at
    least ``min_area`` pixels. One piece where nothing cuts it."""
    core = cv2.morphologyEx(blob.astype(np.uint8), cv2.MORPH_OPEN,
                            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (strip_px, strip_px))).astype(bool)
    parts = _components(core, min_area)
    if len(parts) != 1:
        return parts or [blob]
    return _watershed_cut(parts[0], min_area)


def _floor_hull(floor_like: np.ndarray, height: Optional[np.ndarray] = None,
                tolerance: float = 0.0) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
    """Convex hulls (bool masks) of the largest floor-coloured area, of the large ones together and
    of the floor's area, and how many large ones there are.

    A tray region found from the walls may reach over the table beside the tray; the
    plain floor itself is one convex area, which the bricks on it cut into pieces: the
    second hull joins every piece at least a tenth of the largest. A row of bricks can cut off
    a strip of floor smaller than that (between the bricks and a wall), and the bricks beyond it
    belong to the tray too: the third hull (the floor's area, where the detector looks for bricks)
    also joins the pieces at least ``SMALL_FLOOR_PIECE`` of the largest that lie at the floor's
    height. A plain floor's disparities are a matcher's guesses, so that is judged by how often:
    the share of a piece's pixels within ``tolerance`` (metres) of the largest piece's median
    ``height`` must be at least half the largest piece's own share. A tray's lit rim or the table
    beyond it, of the floor's colour, falls short of that (one in ten or fewer, against a third or
    more on the floor). Without heights on the largest piece the third hull is the second.
    """
    m = cv2.morphologyEx(floor_like.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    if n < 2:
        return floor_like, floor_like, 0, floor_like
    area = stats[1:, cv2.CC_STAT_AREA]
    first = 1 + int(np.argmax(area))
    large = 1 + np.flatnonzero(area >= 0.1 * area.max())
    reach = large
    on_first = np.array([np.nan]) if height is None else height[lab == first]
    if np.isfinite(on_first).any():
        ref = np.nanmedian(on_first)

        def agree(h: np.ndarray) -> float:   # share of heights within the tolerance of the reference
            return float(np.mean(np.abs(h - ref) < tolerance))

        least = 0.5 * agree(on_first)
        small = [k for k in 1 + np.flatnonzero(area >= SMALL_FLOOR_PIECE * area.max()) if k not in large]
        reach = np.concatenate([large, [k for k in small if agree(height[lab == k]) >= least]]).astype(int)
    largest, hull, wide = (_hull(np.isin(lab, ks)) for ks in ([first], large, reach))
    return largest, hull, len(large), wide


def _tray_plastic(ch: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """Pixels of the floor's plastic, lit or in shade: their chromaticity (``ch``, from
    :func:`~rapnet.perception.colour.chromaticity`) within ``PLASTIC_CHROMATICITY`` of the floor's. The walls' inner faces are
    the floor's plastic in shade: 40 L* darker and more, their Lab chroma shrunk with it, their
    chromaticity the floor's."""
    ref = np.median(ch[floor], axis=0) if floor.any() else np.full(3, np.inf, np.float32)
    return same_plastic(ch, ref)


def _over_wall(piece: np.ndarray, wall: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``piece`` grown into the ``wall`` pixels of its colour label that connect to it: a brick
    standing against a wall shows its upper part and top over the wall's inner face."""
    ks = labels[piece]
    ks = ks[ks >= 0]
    if not len(ks):
        return piece
    grow = wall & (labels == np.bincount(ks).argmax())
    if not grow.any():
        return piece
    _, comp = cv2.connectedComponents((piece | grow).astype(np.uint8), connectivity=8)
    keep = np.unique(comp[piece])
    return np.isin(comp, keep[keep > 0])


def _mode_filter(labels: np.ndarray, n: int, size: int) -> np.ndarray:
    """Each labelled pixel takes the most frequent label of its ``size`` x ``size`` window."""
    best = np.full(labels.shape, -1, np.int16)
    top = np.zeros(labels.shape, np.float32)
    for i in range(n):
        m = labels == i
        if not m.any():
            continue
        c = cv2.boxFilter(m.astype(np.float32), -1, (size, size), normalize=False)
        win = (c > top) & (labels >= 0)
        best[win], top[win] = i, c[win]
    return best


def _colour_pieces(blob: np.ndarray, labels: np.ndarray, lab: np.ndarray, merge_de: float,
                   min_area: int, ch: Optional[np.ndarray] = None) -> list[np.ndarray]:
    """``blob`` cut along colour-label borders; neighbouring pieces of similar mean Lab merged again.

    Shading splits one brick into labels of neighbouring colours (bright red and dark red
    on a shadowed side); two touching bricks of different plastics differ by more than
    ``merge_de`` (CIE76 Delta E) in their mean colour, or, with ``ch`` (the image's
    :func:`~rapnet.perception.colour.chromaticity`), by more than ``PLASTIC_CHROMATICITY``
    in their chromaticity, which shading leaves alone (bright and dark green lie within
    ``merge_de`` of each other, not within one chromaticity). A piece smaller than
    ``min_area`` joins its one touching neighbour nearest in colour.
    """
    pieces = []
    for i in np.unique(labels[blob]):
        if i < 0:
            continue
        pieces += _components(blob & (labels == i), max(8, min_area // 4))
    if len(pieces) <= 1:
        return [blob] if not pieces or blob.sum() >= min_area else []
    means = [np.median(lab[p], axis=0) for p in pieces]
    chroma = [np.median(ch[p], axis=0) for p in pieces] if ch is not None else None
    parent = list(range(len(pieces)))

    def root(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    grown = [cv2.dilate(p.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) for p in pieces]
    small = [p.sum() < min_area for p in pieces]
    for a in range(len(pieces)):
        for b in range(a + 1, len(pieces)):
            if not (small[a] or small[b]) and (grown[a] & pieces[b]).any() and \
                    np.linalg.norm(means[a] - means[b]) < merge_de and \
                    (chroma is None or same_plastic(chroma[a], chroma[b])):
                parent[root(a)] = root(b)
    # a small piece (a shaded edge, a stud's highlight) joins the one neighbour nearest its colour:
    # joining every neighbour made it a bridge between two bricks of different plastics
    for a in np.flatnonzero(small):
        near = [b for b in range(len(pieces)) if b != a and (grown[a] & pieces[b]).any()]
        if near:
            b = min(near, key=lambda k: np.linalg.norm(means[a] - means[k]))
            parent[root(a)] = root(b)
    groups: dict[int, np.ndarray] = {}
    for k, p in enumerate(pieces):
        r = root(k)
        groups[r] = groups[r] | p if r in groups else p.copy()
    return [g for g in groups.values() if g.sum() >= min_area]


def nearest_colour(lab: np.ndarray, config: PerceptionConfig, side: Optional[np.ndarray] = None,
                   clipped: Optional[np.ndarray] = None) -> Optional[tuple[str, float]]:
    """The colour of one object's Lab colour (3,) and its score, or None when even the nearest
    model (Mahalanobis) is beyond ``max_colour_distance``. The config's colour classifier names
    it where there is one (score: its probability; ``side`` and ``clipped`` are the rest of its
    inputs, :meth:`~rapnet.perception.colour.ColourClassifier.features`); else the nearest model
    (score ``exp(-d^2 / 2 max^2)``)."""
    d = [float(np.sqrt((lab - c.mean) @ c.inv_cov @ (lab - c.mean))) for c in config.colours]
    if not d or min(d) > config.max_colour_distance:
        return None
    clf = config.colour_classifier
    if clf is not None:
        p = clf.probabilities(np.asarray(lab, np.float32)[None], None if side is None else np.asarray(side)[None],
                              None if clipped is None else np.asarray(clipped)[None])[0]
        k = int(np.argmax(p))
        return clf.names[k], float(p[k])
    i = int(np.argmin(d))
    return config.colours[i].name, float(np.exp(-0.5 * (d[i] / config.max_colour_distance) ** 2))


class ColourShapeDetector:
    """The classical brick detector (satisfies :class:`rapnet.perception.types.Detector`).

    Args:
        config: colour models and thresholds.
        floor: the tray floor of this frame (from :func:`find_floor` on the same disparity),
            or None to search the whole image by colour alone.
        recheck: optional; given a blob's mask (bool (H, W)) of a known colour that the
            detection disparity puts on the floor, returns heights above the floor (float32
            (H, W), metres, NaN invalid) from a finer match (e.g. ROI stereo), or None. A
            plain brick's top is often beyond a full-frame matcher (its disparity there is
            the floor's, propagated); the blob is kept when the finer heights lift it, or, over
            a known plain floor, when its colour is far from the floor's (``_unlike_floor``).
        focal_px: optional focal length of the rectified left view, pixels. With it, a group of
            the floor's own colour (``_floor_coloured``) whose hull is larger than the largest
            brick can look at the nearest reachable depth (:func:`largest_brick_px`) is taken as
            several bricks and the floor between them, not as one brick.
    """

    def __init__(self, config: PerceptionConfig, floor: Optional[Floor] = None,
                 recheck: Optional[Callable[[np.ndarray], Optional[np.ndarray]]] = None,
                 focal_px: Optional[float] = None):
        self.config = config
        self.floor = floor
        self.recheck = recheck
        self.max_brick_px = None if focal_px is None else largest_brick_px(config, focal_px)
        self._floor_lab: Optional[np.ndarray] = None   # a plain floor's Lab, once _floor_model found one
        self.gains = np.ones(3)   # the last frame's camera gains (B, G, R), see _balanced
        self._image: Optional[np.ndarray] = None   # the frame detect() reads (raw colours)

    def detect(self, image: np.ndarray, disparity: Optional[np.ndarray] = None) -> Sequence[Detection]:
        cfg = self.config
        self._image = image  # the raw colours, for the channels the sensor clipped (_classified)
        lab = to_lab(image)
        H, W = lab.shape[:2]
        height = self.floor.height if self.floor is not None else None
        wall = None  # the walls' inner faces in view, less the tray's plastic (a known tray only)
        ch = chromaticity(image)
        if height is not None:
            floor_like = self._floor_model(lab, ch)
            if floor_like is not None:  # a plain floor: its disparities are guesses, its colour is known
                cand = self._floor_hull & ~floor_like
                if self.floor.inside is not None:  # bricks standing against a wall show over its inner face
                    wall = self.floor.inside & ~self._floor_hull & ~_tray_plastic(ch, floor_like & self._floor_hull)
            else:
                cand = self.floor.region & np.isfinite(height) & (height > cfg.mm("min_height_mm"))
        else:
            cand = np.ones((H, W), bool)
        k = 2 * cfg.open_px + 1
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
        cand = cv2.morphologyEx(cand.astype(np.uint8), cv2.MORPH_OPEN, kernel).astype(bool)
        if wall is not None:
            wall = cv2.morphologyEx(wall.astype(np.uint8), cv2.MORPH_OPEN, kernel).astype(bool) & ~cand
        labels, _ = classify_pixels(lab, list(cfg.colours), np.inf, cand if wall is None else cand | wall)
        labels = _mode_filter(labels, len(cfg.colours), 7)
        out: list[Detection] = []
        for blob in _components(cand, cfg.min_area_px):
            for piece in _colour_pieces(blob, labels, lab, cfg.merge_delta_e, cfg.min_area_px, ch):
                if wall is not None:
                    piece = _over_wall(piece, wall, labels)
                for sub in self._steps(piece, height):
                    for part in _split_shape(sub, cfg.min_area_px):
                        det = self._kept(part, height, lab)
                        if det is not None:
                            out.append(det)
        if height is not None and floor_like is not None and cfg.floor_edge is not None and self.recheck is not None:
            for part in self._floor_coloured(lab, out):
                det = self._kept(part, height, lab, always_recheck=True)
                if det is not None:
                    out.append(det)
        return self._balanced(image, out)

    def _balanced(self, image: np.ndarray, found: list[Detection]) -> list[Detection]:
        """``found`` with their colours decided again under the models' lighting: the frame's
        channel gains (:func:`palette_gains` over the blobs' median colours) divided out.
        :attr:`gains` keeps the frame's gains (ones where there was nothing to go by)."""
        cfg = self.config
        self.gains = np.ones(3)
        if cfg.balance_prior is None or not found:
            return found
        med = np.array([np.median(image[d.mask], axis=0) for d in found], np.float64)
        self.gains = palette_gains(med, list(cfg.colours), float(cfg.balance_prior))
        if np.allclose(self.gains, 1.0):
            return found
        lab = balanced_lab(image, self.gains)
        return [self._classified(d.mask, lab) for d in found]

    def _steps(self, piece: np.ndarray, height: Optional[np.ndarray]) -> list[np.ndarray]:
        """``piece`` cut at its height steps; with a recheck, only at steps its finer heights
        show too (the full-frame match makes false steps on a smooth top, which cut one brick
        into pieces of wrong sizes)."""
        cfg = self.config
        subs = _regrow(piece, _split_steps(piece, height, cfg.mm("step_mm"), cfg), cfg.min_area_px)
        if len(subs) > 1 and self.recheck is not None:
            finer = self.recheck(piece)
            if finer is not None:
                subs = _regrow(piece, _split_steps(piece, finer, cfg.mm("step_mm"), cfg), cfg.min_area_px)
        return subs

    def _floor_coloured(self, lab: np.ndarray, found: Sequence[Detection]) -> list[np.ndarray]:
        """Candidate blobs of bricks of the floor's own colour on a plain floor: groups of strong
        Lab gradients (a brick's studs and shaded sides; the plain floor has none) inside the
        floor's area and away from the blobs found already, each as its convex hull."""
        cfg = self.config
        g = np.zeros(lab.shape[:2], np.float32)
        for c in range(3):
            ch = np.ascontiguousarray(lab[..., c], dtype=np.float32)
            g = np.maximum(g, cv2.magnitude(cv2.Sobel(ch, cv2.CV_32F, 1, 0, ksize=3),
                                            cv2.Sobel(ch, cv2.CV_32F, 0, 1, ksize=3)))
        inner = cv2.erode(self._floor_hull.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
        strong = (g > cfg.floor_edge) & inner
        if found:
            taken = np.zeros(strong.shape, np.uint8)
            for d in found:
                taken[d.mask] = 1
            strong &= ~cv2.dilate(taken, np.ones((7, 7), np.uint8)).astype(bool)
        if not strong.any():
            return []
        out = []
        for hull in self._gradient_hulls(strong):
            # a 3 x 3 gradient reaches a pixel beyond the outline it marks
            part = cv2.erode(hull.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & inner
            if part.sum() >= cfg.min_area_px:
                out.append(part)
        return out

    def _gradient_hulls(self, strong: np.ndarray) -> list[np.ndarray]:
        """Convex hulls of the groups of ``strong`` pixels (closed over 7 x 7). A hull larger than
        any brick (``max_brick_px``) spans several bricks and the floor between them: their
        outlines joined by a line of gradients (the foot of a wall, a shadow's edge). Of such a
        group, the areas its closed outlines enclose are kept, less lines (opened over 5 x 5),
        each as its own hull; one still too large is dropped."""
        groups = cv2.morphologyEx(strong.astype(np.uint8), cv2.MORPH_CLOSE,
                                  cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7)))
        out = []
        for comp in _components(groups, max(8, self.config.min_area_px // 4)):
            hull = _hull(comp)
            if self.max_brick_px is None or int(hull.sum()) <= self.max_brick_px:
                out.append(hull)
                continue
            solid = cv2.morphologyEx(fill_holes(comp).astype(np.uint8), cv2.MORPH_OPEN,
                                     cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5)))
            out += [h for h in map(_hull, _components(solid, self.config.min_area_px)) if h.sum() <= self.max_brick_px]
        return out

    def _kept(self, part: np.ndarray, height: Optional[np.ndarray], lab: np.ndarray,
              always_recheck: bool = False) -> Optional[Detection]:
        """The detection of ``part`` if it stands above the floor (rechecked where it seems not to,
        or always with ``always_recheck``)."""
        if not always_recheck and self._above_floor(part, height):
            return self._classified(part, lab)
        if self.recheck is None:
            return None
        det = self._classified(part, lab)
        if det.colour == "unknown" or det.status != Status.OK:
            return None
        finer = self.recheck(part)
        least = None if self.config.recheck_height_mm is None else self.config.mm("recheck_height_mm")
        if finer is not None and self._above_floor(part, finer, least):
            return det
        return det if not always_recheck and self._unlike_floor(part, lab) else None

    def _unlike_floor(self, part: np.ndarray, lab: np.ndarray) -> bool:
        """Whether ``part`` lies on a known plain floor (:attr:`Floor.exact`) and its chroma is at
        least ``FLOOR_CHROMA_APART`` from the floor's: no shading of the floor has that colour, so
        it is an object, even where neither match lifts it (a plain brick lying across the rows,
        its long edges along them: only its two short ends carry disparity, and the floor around
        it fills its top in)."""
        if self._floor_lab is None or not self.floor.exact:
            return False
        ab = np.median(lab[part][:, 1:].astype(np.float64), axis=0)
        return float(np.linalg.norm(ab - self._floor_lab[1:])) >= FLOOR_CHROMA_APART

    def _above_floor(self, mask: np.ndarray, height: Optional[np.ndarray], least: Optional[float] = None) -> bool:
        """Whether the blob's median height above the floor is at least ``least`` (metres;
        default ``min_height_mm``).

        A brick's pixels (its top and the visible sides) have sound disparities and sit
        well above the floor; floor texture, shadows and the table around the tray do not.
        Heights no object can have (further below the floor than ``min_height_mm``, or more
        than ``MAX_HEIGHT_WALLS`` wall heights above it) are a matcher's guesses on a
        textureless top, not measurements, and are left out of the median: otherwise a
        plain brick whose top the full-frame matcher could not match is never detected.
        """
        if height is None:
            return True
        h = height[mask]
        h = h[np.isfinite(h)]
        h = h[_plausible(h, self.config)]
        least = self.config.mm("min_height_mm") if least is None else least
        return len(h) > 0 and float(np.median(h)) >= least

    def _classified(self, mask: np.ndarray, lab: np.ndarray) -> Detection:
        """A detection of ``mask`` with the colour nearest to its median Lab (or unknown)."""
        cfg = self.config
        med = np.median(lab[mask], axis=0)
        if med[0] < UNLIT_L:
            return self._unknown_colour(mask, f"a {int(mask.sum())} px blob too dark to tell its colour (median "
                                              f"lightness {med[0]:.1f} of 100): unlit, a deep shadow")
        clipped = None if self._image is None else clipped_channels(np.median(self._image[mask], axis=0))
        near = nearest_colour(med, cfg, clipped=clipped)
        if near is None:
            return self._unknown_colour(mask, f"a {int(mask.sum())} px blob above the floor (median Lab "
                                              f"{np.round(med, 1).tolist()}) matches none of the configured colours "
                                              f"within {cfg.max_colour_distance} sigma")
        return self._detection(mask, *near)

    def _floor_model(self, lab: np.ndarray, ch: Optional[np.ndarray] = None) -> Optional[np.ndarray]:
        """Pixels of the plain floor's colour, or None when the floor is textured (or unknown).

        The floor's colour is the most populous chroma (a, b) in the middle of the tray
        region (the floor, even where the region reaches over the table). The floor is
        plain when at least 30 % of the middle lies within 8 of that chroma and the convex
        hull of the largest floor-coloured area covers at
        least 45 % of the middle (a textured floor's largest plain patch does not; the hull
        of the floor's area, :func:`_floor_hull`'s third, is kept in ``self._floor_hull``). A pixel
        is floor-coloured when its chroma is within ``floor_colour_distance`` sigma of the
        floor's and its lightness at most ``FLOOR_DARKER`` below and ``FLOOR_LIGHTER`` above
        it: shading (the walls' shadows, the floor near them) darkens far more than it
        changes chroma, and seldom lightens; a lighter brick of a like chroma (tan on olive)
        is no floor. With ``ch`` (the image's :func:`~rapnet.perception.colour.chromaticity`), a darker pixel (by at
        most ``FLOOR_DARKER``) of the floor's chromaticity is floor too: shade shrinks the Lab
        chroma with the lightness, so deep shadows fail the chroma test (:func:`_tray_plastic`).
        """
        cfg = self.config
        dist = cv2.distanceTransform(self.floor.region.astype(np.uint8), cv2.DIST_L2, 3)
        core = dist >= 0.4 * dist.max()  # the middle of the region: the floor, even where the region is too large
        px = lab[core][:: max(1, int(core.sum()) // 20000)].astype(np.float64)
        if len(px) < 200:
            return None
        # the most populous chroma (4 x 4 bins of a, b), then the pixels near it
        q = np.floor(px[:, 1:] / 4.0).astype(np.int64)
        keys, counts = np.unique(q[:, 0] * 1000 + q[:, 1], return_counts=True)
        k = keys[np.argmax(counts)]
        mode = np.array([np.floor_divide(k + 500, 1000), (k + 500) % 1000 - 500]) * 4.0 + 2.0
        near = px[np.all(np.abs(px[:, 1:] - mode) < 8.0, axis=1)]
        if len(near) < max(100, 0.3 * len(px)):
            return None
        centre = np.median(near, axis=0)
        cov = np.cov(near[:, 1:].T) + np.eye(2)
        if np.sqrt(np.linalg.eigvalsh(cov).max()) > cfg.floor_max_std:
            return None
        diff = lab[..., 1:].reshape(-1, 2).astype(np.float64) - centre[1:]
        d2 = np.einsum("ni,ij,nj->n", diff, np.linalg.inv(cov), diff).reshape(lab.shape[:2])
        dl = lab[..., 0] - centre[0]
        like = (d2 < cfg.floor_colour_distance ** 2) & (dl > -FLOOR_DARKER) & (dl < FLOOR_LIGHTER)
        if ch is not None:  # shade shrinks the chroma with the lightness: a darker pixel of the
            # floor's chromaticity is the floor in shade (a brick's shadow), within FLOOR_DARKER too
            like |= _tray_plastic(ch, like & core) & (dl < 0) & (dl > -FLOOR_DARKER)
        largest, hull, pieces, wide = _floor_hull(like & self.floor.region, self.floor.height,
                                                  cfg.mm("min_height_mm"))
        # a textured floor: its largest plain patch is not the tray's middle, nor do a few large
        # patches together span it (a crowded plain floor's do: the bricks cut it into pieces,
        # 2-5 of them on the renders, where a texture's patches of one colour were 11 and more)
        spread = largest[core].mean()
        if spread < 0.45 and (spread < 0.2 or hull[core].mean() < 0.95 or pieces > CROWDED_FLOOR_PIECES):
            return None
        self._floor_hull, self._floor_lab = wide, centre
        return like

    def _unknown_colour(self, mask: np.ndarray, reason: str) -> Detection:
        """A detection of ``mask`` of no colour, UNKNOWN_COLOUR with ``reason`` (unless the border
        cuts it, which it says first)."""
        det = self._detection(mask, "unknown", 0.0)
        if det.status == Status.OK:
            det.status, det.reason = Status.UNKNOWN_COLOUR, reason
        return det

    def _detection(self, mask: np.ndarray, colour: str, score: float) -> Detection:
        cfg = self.config
        box = blob_box(mask)
        H, W = mask.shape
        b = cfg.border_margin_px
        det = Detection(box=box, colour=colour, score=score, mask=mask)
        if box.x < b or box.y < b or box.x + box.w > W - b or box.y + box.h > H - b:
            det.status, det.reason = Status.CUT_BY_BORDER, "the blob reaches the image border"
        return det


def _colour_detector(config=None) -> ColourShapeDetector:
    """``build_detector("colour", config=PATH)``: the colour/shape detector on the image alone
    (no floor: the whole image is searched by colour)."""
    from rapnet.perception.config import load_perception_config

    return ColourShapeDetector(load_perception_config(config), None)


def _register() -> None:
    from rapnet.perception.registry import register_detector

    register_detector("colour", _colour_detector)


_register()
