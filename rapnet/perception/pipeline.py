"""The classical perception stage: a rectified stereo pair -> located bricks.

1. A full-frame disparity with the detection preset (``detection_method``, e.g.
   census-sgm) over the disparities of the reachable depths ``z_range_m`` (d = f*B/z).
2. The tray floor and heights above it (:func:`~rapnet.perception.geometry.find_floor`), then
   :class:`~rapnet.perception.detect.ColourShapeDetector`.
3. For each detection, ROI stereo with the localisation preset: its box (plus a few
   pixels) over the same disparity range (:func:`rapnet.roi.match_roi_depth`), only the
   object's pixels.
4. :func:`~rapnet.perception.localise.measure_brick` on the mask and the ROI disparity (with a
   learned preset and ``unary_top``, the ROI cost's own winners beside it, for the top's height);
   the target's pose in the camera frame and, with ``T_base_cam``, in the base frame.
5. Touching pieces of one brick joined (``_merge_fragments``); the two ends of one brick that
   another brick lying across its middle parts joined too, as a doubtful target (``_join_hidden``);
   a target of no known size that is two bricks of one colour (joined by a few pixels of blur or
   shade) taken as both, where its mask less thin strips cuts into pieces that each locate as a
   sure brick (``_split_unknown``); every colour decided again under the gains of the sure bricks
   (:func:`recoloured`).

Bad input never raises here: a rig without rectification gives colour-only detections
with status ``no_calibration``; an empty tray gives no targets.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from rapnet.io.transform import load_transform
from rapnet.perception.config import PerceptionConfig
from rapnet.perception.detect import ColourShapeDetector
from rapnet.perception.geometry import Floor, Rig, find_floor
from rapnet.perception.localise import BRICK_H_M, measure_brick, symmetry_rad, yaw_mod
from rapnet.perception.types import Status, Target
from rapnet.perception.workspace import Workspace, known_floor
from rapnet.roi import Box, match_roi_depth
from rapnet.types import StereoCalibration

__all__ = ["BrickLocator", "LocateResult", "load_transform", "fragment_pairs", "hidden_pairs", "recoloured", "colour_inputs",
           "top_face", "ColourInputs"]


@dataclass
class LocateResult:
    """Targets of one frame, with what produced them (for drawing and benchmarks)."""

    targets: list
    detection_disparity: Optional[np.ndarray] = None
    floor: Optional[Floor] = None
    timings: dict = field(default_factory=dict)
    d_range: Optional[tuple[int, int]] = None


class BrickLocator:
    """Detect and locate bricks in rectified stereo pairs of one rig.

    Args:
        config: perception settings (colour models, thresholds, depth range).
        calib: the rig; without rectification (P1, P2) every target gets ``no_calibration``.
        method: stereo preset of the per-target ROI matching (any rapnet preset).
        T_base_cam: optional 4x4 camera -> robot base transform.
        roi_pad: pixels added around each detection's box for ROI matching.
        workspace: optional known tray (:class:`~rapnet.perception.workspace.Workspace`, e.g.
            from a cell); with ``T_base_cam`` the floor plane and tray region come from it
            instead of being estimated from the disparity.
    """

    def __init__(self, config: PerceptionConfig, calib: Optional[StereoCalibration], method: str = "luo-onnx-roi",
                 T_base_cam: Optional[np.ndarray] = None, roi_pad: int = 4, workspace: Optional[Workspace] = None):
        from rapnet.stereo import StereoMatcher

        self.config, self.calib, self.roi_pad, self.workspace = config, calib, int(roi_pad), workspace
        self._roi_cache: Optional[dict] = None   # ROI matches by box while locate() runs (see _match_box)
        self.T_base_cam = None if T_base_cam is None else np.asarray(T_base_cam, np.float64)
        self.rectified = calib is not None and calib.is_rectified
        self.matcher = StereoMatcher.from_preset(method)
        self.det_matcher = (self.matcher if config.detection_method == method
                            else StereoMatcher.from_preset(config.detection_method))

    def _search_range(self, width: int) -> tuple[int, int]:
        """The disparities of the config's reachable depths."""
        from rapnet.roi import disparity_search_range

        z0, z1 = self.config.z_range_m
        return disparity_search_range(self.calib, z0, z1, width=width)

    def detection_disparity(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, tuple[int, int]]:
        """Full-frame disparity of the detection preset over the reachable depths."""
        d0, d1 = self._search_range(left.shape[1])
        return self.det_matcher.compute(left, right, d0, d1).data, (d0, d1)

    def locate(self, left: np.ndarray, right: np.ndarray, detection_disparity: Optional[np.ndarray] = None,
               floor: Optional[Floor] = None) -> LocateResult:
        """Targets in ``left``/``right`` (BGR uint8, rectified); ``detection_disparity``/``floor`` reuse earlier ones."""
        self._roi_cache = {}
        try:
            return self._locate(left, right, detection_disparity, floor)
        finally:
            self._roi_cache = None

    def _locate(self, left, right, detection_disparity, floor) -> LocateResult:
        from rapnet.types import check_pair_images

        check_pair_images(left, right)
        t0 = time.perf_counter()
        if not self.rectified:
            dets = ColourShapeDetector(self.config, None).detect(left)
            reason = ("the rig file has no rectified calibration (P1, P2): no focal length and baseline, "
                      "so no depth; rectify with `rapnet calibrate`")
            return LocateResult([Target(i + 1, d, Status.NO_CALIBRATION, reason) for i, d in enumerate(dets)],
                                timings={"total": time.perf_counter() - t0})
        if detection_disparity is None:
            detection_disparity, rng = self.detection_disparity(left, right)
        else:  # a caller's (e.g. a benchmark's, shared by presets): the same reachable depths
            rng = self._search_range(left.shape[1])
        t1 = time.perf_counter()
        rig = Rig.from_calibration(self.calib)
        if floor is None and self.workspace is not None and self.T_base_cam is not None:
            floor = known_floor(self.workspace, self.T_base_cam, rig, detection_disparity)
        can_look_again = floor is None and self.matcher is not self.det_matcher
        if floor is None:
            floor = self._find_floor(detection_disparity, rig, rng, left)
        # no tray in the detection disparity: its detections are needed only if no other frame shows one
        dets = None if can_look_again and (floor is None or not floor.tray_found) else \
            self._detect(left, right, rig, floor, detection_disparity)
        first_rect = floor is not None and floor.rectangle
        if can_look_again and (not dets or not first_rect):
            # no tray, a tray with nothing in it, or a tray outline that is not two opposite walls'
            # rectangle, in the detection disparity (a table texture that preset cannot match makes
            # walls vanish or appear): the localisation preset's own full frame, taken where it shows
            # a tray and, if the first showed one, something in it, or where its tray is the
            # rectangle the first's was not (its time counts in the "detect" stage)
            alt = self.matcher.compute(left, right, *rng).data
            alt_floor = self._find_floor(alt, rig, rng, left)
            if alt_floor is not None and alt_floor.tray_found:
                better = alt_floor.rectangle and not first_rect
                if better or not dets:
                    alt_dets = self._detect(left, right, rig, alt_floor, alt)
                    if better or alt_dets or dets is None:
                        detection_disparity, floor, dets = alt, alt_floor, alt_dets
        if dets is None:
            dets = self._detect(left, right, rig, floor, detection_disparity)
        if floor is None:
            return LocateResult([], detection_disparity, None, {"detection_disparity": t1 - t0}, rng)
        t2 = time.perf_counter()
        targets = [self._target(i + 1, det, left, right, rig, floor, detection_disparity)
                   for i, det in enumerate(dets)]
        targets = self._merge_fragments(targets, left, right, rig, floor, detection_disparity)
        targets = self._join_hidden(targets, left, right, rig, floor, detection_disparity)
        targets = self._split_unknown(targets, left, right, rig, floor, detection_disparity)
        targets = self._size_opinion(targets, left, right, rig, floor, detection_disparity)
        recoloured(targets, left, self.config, rig)
        t3 = time.perf_counter()
        return LocateResult(targets, detection_disparity, floor,
                            {"detection_disparity": t1 - t0, "detect": t2 - t1, "localise": t3 - t2,
                             "total": t3 - t0}, rng)

    def _detect(self, left: np.ndarray, right: np.ndarray, rig: Rig, floor: Optional[Floor], disp: np.ndarray) -> list:
        """The detector's detections on ``floor`` (none without one)."""
        if floor is None:
            return []
        return list(ColourShapeDetector(self.config, floor, self._recheck(left, right, rig, floor), rig.focal_px)
                    .detect(left, disp))

    def _find_floor(self, disp: np.ndarray, rig: Rig, rng: tuple[int, int], left: np.ndarray) -> Optional[Floor]:
        tf = None if self.config.tray_floor_mm is None else self.config.mm("tray_floor_mm")
        return find_floor(disp, rig, self.config.mm("wall_height_mm"), invalid_left_px=rng[1], tray_floor_m=tf,
                          image=left)

    def _match_box(self, left: np.ndarray, right: np.ndarray, box: Box):
        """ROI stereo in ``box`` over the reachable depths, matched once per box and frame: the
        detector's recheck of a blob and the localisation of its detection share one match."""
        cache, key = self._roi_cache, (box.x, box.y, box.w, box.h)
        if cache is not None and key in cache:
            return cache[key]
        z0, z1 = self.config.z_range_m
        r = match_roi_depth(self.matcher, left, right, box, self.calib, z0, z1, unary=self.config.unary_top)
        if cache is not None:
            cache[key] = r
        return r

    def _roi_box(self, b: Box, shape) -> Box:
        H, W = shape[:2]
        p = self.roi_pad
        return Box(max(0, b.x - p), max(0, b.y - p), min(W, b.x + b.w + p) - max(0, b.x - p),
                   min(H, b.y + b.h + p) - max(0, b.y - p))

    def _merge_fragments(self, targets: list, left, right, rig: Rig, floor: Floor,
                         detection_disparity: Optional[np.ndarray]) -> list:
        """Touching targets of one colour, or of one plastic lit and in shade, whose tops lie at one
        height, joined where together they make one known brick (pairs from :func:`fragment_pairs`):
        a plain top the detection disparity cannot match shows false height steps, which cut one
        brick into pieces, and shade gives a brick's side the darker colour of its plastic."""
        band = self.config.mm("top_band_mm")

        def colour(a, b, _):   # pieces of one plastic in two colours: the larger is the top, seen from above
            return (a if a.detection.mask.sum() >= b.detection.mask.sum() else b).detection.colour

        return self._join_pairs(targets, lambda ts: [(a, b, None) for a, b in fragment_pairs(ts, band, left)],
                                colour, lambda t, a, b, _: t.status == Status.OK,
                                left, right, rig, floor, detection_disparity)

    def _join_hidden(self, targets: list, left, right, rig: Rig, floor: Floor,
                     detection_disparity: Optional[np.ndarray]) -> list:
        """Two pieces of one brick that another brick lying across it parts (pairs from
        :func:`hidden_pairs`), joined where together they locate as one known brick of a size
        neither piece has; the joined target is doubtful (its middle is under the other brick,
        which a pick loop takes first) and its visible fraction is its pixels' share of the
        pieces' hull."""
        band = self.config.mm("top_band_mm")

        def keep(t, a, b, hull):
            if t.status != Status.OK or t.detection.size in (a.detection.size, b.detection.size):
                return False
            union = a.detection.mask | b.detection.mask
            t.extra["hull_visible"] = float(union.sum()) / float(hull.sum())
            t.visible_fraction = min(t.visible_fraction, t.extra["hull_visible"])
            t.doubt = t.doubt or (f"two pieces of one {t.detection.colour} brick parted by a higher one lying "
                                  "across it, taken as one")
            return True

        return self._join_pairs(targets, lambda ts: hidden_pairs(ts, band), lambda a, b, _: a.detection.colour,
                                keep, left, right, rig, floor, detection_disparity)

    def _join_pairs(self, targets: list, pairs, colour, keep, left, right, rig: Rig, floor: Floor,
                    detection_disparity: Optional[np.ndarray]) -> list:
        """The joining loop of :meth:`_merge_fragments` and :meth:`_join_hidden`: for each pair
        ``(a, b, info)`` that ``pairs(targets)`` lists, in its order, the union of the two masks is
        located as one target (``a``'s id, ``colour(a, b, info)``); where ``keep(t, a, b, info)``
        takes it (and may amend it), it replaces ``a``, ``b`` goes, and the pairs are listed again.
        A pair measured in vain is not measured again."""
        from rapnet.perception.detect import blob_box
        from rapnet.perception.types import Detection

        failed: set[tuple[int, int]] = set()
        joined = True
        while joined:
            joined = False
            for a, b, info in pairs(targets):
                if (id(a), id(b)) in failed:
                    continue
                union = a.detection.mask | b.detection.mask
                det = Detection(blob_box(union), colour(a, b, info), score=max(a.detection.score, b.detection.score),
                                mask=union)
                t = self._target(a.id, det, left, right, rig, floor, detection_disparity)
                if keep(t, a, b, info):
                    targets = [t if x is a else x for x in targets if x is not b]
                    joined = True
                    break
                failed.add((id(a), id(b)))
        return targets

    def _split_unknown(self, targets: list, left, right, rig: Rig, floor: Floor,
                       detection_disparity: Optional[np.ndarray]) -> list:
        """A target of no known size that is two or more bricks of one colour touching at one
        height (which neither the height steps nor its outline's shape cut): its mask less thin
        strips (a neighbour's shaded side), cut by a watershed on its distance transform, is
        taken as the pieces where every piece is a located brick of a known size."""
        from rapnet.perception.detect import blob_box, split_pieces

        out = []
        free = max((t.id for t in targets), default=0) + 1   # ids for the second piece on
        for t in targets:
            if t.status != Status.UNKNOWN_SIZE or t.detection.mask is None:
                out.append(t)
                continue
            pieces = split_pieces(t.detection.mask, self.config.min_area_px)
            located = []
            if len(pieces) >= 2:
                ids = [t.id] + list(range(free, free + len(pieces) - 1))
                for tid, piece in zip(ids, pieces):
                    det = dataclasses.replace(t.detection, box=blob_box(piece), mask=piece, size=None)
                    located.append(self._target(tid, det, left, right, rig, floor, detection_disparity))
            if located and all(x.status == Status.OK and not x.doubt for x in located):
                out += located
                free += len(located) - 1
            else:
                out.append(t)
        return out

    def _recheck(self, left, right, rig: Rig, floor: Floor):
        """The detector's recheck: heights above ``floor`` from ROI stereo in a blob's box
        (the localisation preset, over the reachable depths); None where it cannot match."""
        from rapnet.errors import RapnetError
        from rapnet.perception.detect import blob_box
        from rapnet.perception.geometry import points_from_disparity, plane_height

        def heights(mask: np.ndarray):
            try:
                r = self._match_box(left, right, self._roi_box(blob_box(mask), left.shape))
            except RapnetError:
                return None
            disp = np.where(mask, r.disparity.data, np.nan).astype(np.float32)
            return plane_height(points_from_disparity(disp, rig), floor.plane).astype(np.float32)

        return heights

    def localise(self, tid: int, det, left: np.ndarray, right: np.ndarray, floor: Floor,
                 detection_disparity: Optional[np.ndarray] = None) -> Target:
        """One detection (e.g. a tracked box with its mask) located in 3D: ROI stereo in its
        box over the reachable depths, then :func:`measure_brick` on the tray ``floor``."""
        return self._target(tid, det, left, right, Rig.from_calibration(self.calib), floor, detection_disparity)

    def _size_opinion(self, targets: list, left, right, rig: Rig, floor: Floor,
                      detection_disparity: Optional[np.ndarray] = None) -> list:
        """The size model's second opinion (:mod:`~rapnet.perception.size_model`): a located target
        that it gives another size with at least ``size_model_confidence`` is measured again as that
        size, and takes it where the footprint fits (within ``LOOSE_TOLERANCE`` times the tolerance,
        with a doubt, where the model gives it at least ``size_model_loose``); a target of no size
        within the tolerance takes the looser fit where the model names that size with at least
        ``size_model_loose`` (:meth:`_loose_unknown`). Every target it saw keeps the model's
        probability of its final size in ``extra['size_model_p']``, and of ``none`` in
        ``extra['size_model_none_p']``. With ``size_model_relabel``, a located target whose footprint
        fits the model's size neither way takes that size where the model gives it at least that,
        keeping the footprint's measurement with a doubt (:func:`relabelled`); with
        ``size_model_unknown``, so does a target of no size even within twice the tolerance
        (:meth:`_free_unknown`), where the model gives its size at least that. With
        ``size_model_none``, a target whose ``none`` the model
        gives at least that is no brick (``Status.NOT_A_BRICK``): on the renders, a distractor
        located as a brick, the tray, or a mask across several objects."""
        from rapnet.perception.size_model import SIZE_CLASSES, target_inputs

        model = self.config.size_model
        if model is None:
            return targets
        loose = self._loose_unknown(targets, left, right, rig, floor, detection_disparity)
        free = self._free_unknown(targets, loose, left, right, rig, floor, detection_disparity)
        probes = [loose.get(i, free.get(i, t)) for i, t in enumerate(targets)]
        seen = [(i, x) for i, x in enumerate(target_inputs(t, left, floor, rig) for t in probes) if x is not None]
        if not seen:
            return targets
        probs = model.probabilities(np.stack([x[0] for _, x in seen]), np.stack([x[1] for _, x in seen]),
                                    flips=self.config.crop_model_flips)
        out = list(targets)
        none_at = self.config.size_model_none
        for (i, _), p in zip(seen, probs):
            t, sizes = out[i], p[:len(SIZE_CLASSES)]
            p_none = float(p[len(SIZE_CLASSES)])   # the model's last output: none
            if i in loose or i in free:   # a target of no size within the tolerance, measured again
                cand, k = loose.get(i, free.get(i)), int(np.argmax(sizes))
                if i in loose and SIZE_CLASSES[k] == cand.detection.size and sizes[k] >= self.config.size_model_loose \
                        and p_none < SURE_NONE_P:   # the looser fit names the model's size
                    cand.doubt = cand.doubt or (
                        f"its footprint fits no size within {self.config.size_tolerance_mm} mm; the size model "
                        f"takes it for the {cand.detection.size} it fits within {LOOSE_TOLERANCE:g} times that "
                        f"(p {sizes[k]:.2f})")
                    cand.extra.update(size_model_p=float(sizes[k]), size_model_none_p=p_none, size_rule=None)
                    out[i] = cand
                elif self.config.size_model_unknown is not None and sizes[k] >= self.config.size_model_unknown \
                        and p_none < SURE_NONE_P and SIZE_CLASSES[k] in self.config.sizes:
                    # no fit names it: the model's size, at the footprint's position
                    out[i] = relabelled(cand, SIZE_CLASSES[k], float(sizes[k]))
                    out[i].extra.update(size_rule=None, size_model_p=float(sizes[k]), size_model_none_p=p_none,
                                        size_unknown=True)
                continue
            if none_at is not None and p_none >= none_at:   # no brick: no position either
                out[i] = Target(t.id, t.detection, Status.NOT_A_BRICK,
                                f"the size model takes it for no brick (p {p_none:.2f} >= size_model_none {none_at}): "
                                f"a distractor, the tray or a mask across several objects",
                                visible_fraction=t.visible_fraction, extra={**t.extra, "size_model_none_p": p_none})
                continue
            k = int(np.argmax(sizes))
            best = SIZE_CLASSES[k]
            if best != t.detection.size and sizes[k] >= self.config.size_model_confidence and best in self.config.sizes:
                again = self._target(t.id, dataclasses.replace(t.detection), left, right, rig, floor,
                                     detection_disparity, sizes=(best,))
                loose_at = self.config.size_model_loose
                if not (again.ok and again.detection.size == best) and loose_at is not None and sizes[k] >= loose_at:
                    # the model's size misses the footprint by more than the tolerance: a looser one,
                    # where the model is sure enough (the rule's footprint of a pile is often off)
                    again = self._target(t.id, dataclasses.replace(t.detection), left, right, rig, floor,
                                         detection_disparity, sizes=(best,),
                                         tolerance_mm=LOOSE_TOLERANCE * self.config.size_tolerance_mm)
                    if again.ok and again.detection.size == best:
                        again.doubt = again.doubt or (
                            f"the size model takes it for a {best} (p {sizes[k]:.2f}), which its footprint fits only "
                            f"within {LOOSE_TOLERANCE:g} times {self.config.size_tolerance_mm} mm")
                if again.ok and again.detection.size == best:
                    again.doubt = t.doubt or again.doubt
                    if "hull_visible" in t.extra:   # a joined brick (_join_hidden): its hidden middle stays hidden
                        again.extra["hull_visible"] = t.extra["hull_visible"]
                        again.visible_fraction = min(again.visible_fraction, t.extra["hull_visible"])
                    again.extra["size_rule"] = t.detection.size
                    out[i] = t = again
                elif t.ok and self.config.size_model_relabel is not None and sizes[k] >= self.config.size_model_relabel \
                        and p_none < SURE_NONE_P:
                    out[i] = t = relabelled(t, best, float(sizes[k]))
            if t.detection.size in SIZE_CLASSES:
                t.extra["size_model_p"] = float(p[SIZE_CLASSES.index(t.detection.size)])
            t.extra["size_model_none_p"] = p_none
        return out

    def _loose_unknown(self, targets: list, left, right, rig: Rig, floor: Floor,
                       detection_disparity: Optional[np.ndarray]) -> dict:
        """{index: target} of the targets of no known size (``unknown_size``) that measured with
        ``LOOSE_TOLERANCE`` times ``size_tolerance_mm`` are located bricks: candidates that
        :meth:`_size_opinion` keeps where the size model names the same size with at least
        ``size_model_loose`` (a brick partly hidden, or with a neighbour's sliver in its mask,
        that the footprint rule alone cannot size). None of them without ``size_model_loose``."""
        if self.config.size_model_loose is None:
            return {}
        loose = self._unknown_measured(targets, LOOSE_TOLERANCE * self.config.size_tolerance_mm, {},
                                       left, right, rig, floor, detection_disparity)
        for again in loose.values():
            again.extra["size_loose"] = True
        return loose

    def _free_unknown(self, targets: list, loose: dict, left, right, rig: Rig, floor: Floor,
                      detection_disparity: Optional[np.ndarray]) -> dict:
        """{index: target} of the targets of no known size (``unknown_size``) that not even
        :meth:`_loose_unknown` locates, measured as the size their footprint fits best however
        far off (``FREE_TOLERANCE_MM``): candidates that :meth:`_size_opinion` keeps, as the size
        model's size and with a doubt, where the model gives that size at least
        ``size_model_unknown`` (a brick lying on its side or tilted on a pile, or one whose mask
        takes in a sliver of its neighbour). None of them without ``size_model_unknown``."""
        if self.config.size_model_unknown is None:
            return {}
        return self._unknown_measured(targets, FREE_TOLERANCE_MM, loose, left, right, rig, floor, detection_disparity)

    def _unknown_measured(self, targets: list, tolerance_mm: float, skip, left, right, rig: Rig, floor: Floor,
                          detection_disparity: Optional[np.ndarray]) -> dict:
        """{index: target} of the ``unknown_size`` targets with a mask (their indices not in
        ``skip``) that measured again with ``tolerance_mm`` are located bricks."""
        out = {}
        for i, t in enumerate(targets):
            if i not in skip and t.status == Status.UNKNOWN_SIZE and t.detection.mask is not None:
                again = self._target(t.id, dataclasses.replace(t.detection), left, right, rig, floor,
                                     detection_disparity, tolerance_mm=tolerance_mm)
                if again.ok:
                    out[i] = again
        return out

    def _target(self, tid: int, det, left, right, rig: Rig, floor: Floor,
                detection_disparity: Optional[np.ndarray] = None, sizes: Optional[tuple] = None,
                tolerance_mm: Optional[float] = None) -> Target:
        if det.status != Status.OK:
            return Target(tid, det, det.status, det.reason)
        changes = {} if sizes is None else {"sizes": tuple(sizes)}
        if tolerance_mm is not None:
            changes["size_tolerance_mm"] = float(tolerance_mm)
        cfg = dataclasses.replace(self.config, **changes) if changes else self.config   # one check of the copy
        r = self._match_box(left, right, self._roi_box(det.box, left.shape))
        disp = np.where(det.mask, r.disparity.data, np.nan).astype(np.float32)
        m = measure_brick(det.mask, disp, rig, floor.plane, cfg, floor.height, r.disparity.confidence,
                          floor.exact, r.unary)  # read only where ``disp`` is valid
        source, doubt = "roi", ""
        if detection_disparity is not None and not _heights_agree(m, det.mask, floor.height, self.config):
            # the ROI match jumped to a wrong disparity (a repeated pattern, a textureless top), or
            # the detection disparity is wrong there (a shaded face or a fragment of a brick): the
            # full-frame detection disparity, regularised over the whole image, decides, but the
            # target stays doubtful (picked only when no sure target is left)
            roi_h = m.height_above_floor_m
            disp = np.where(det.mask, detection_disparity, np.nan).astype(np.float32)
            m = measure_brick(det.mask, disp, rig, floor.plane, cfg, floor.height, exact_floor=floor.exact)
            source = "detection"
            doubt = (f"the ROI match puts its top {1000 * roi_h:.1f} mm above the floor, the detection disparity "
                     "elsewhere; measured on the detection disparity")
        det.size = m.size
        doubt = doubt or m.doubt
        t = Target(tid, det, m.status, m.reason, visible_fraction=m.visible_fraction, doubt=doubt,
                   extra={"roi_ms": 1000 * r.timings["total"], "valid_pixels": m.valid_pixels,
                          "height_above_floor_m": m.height_above_floor_m, "disparity_source": source, "thickness_m": m.thickness_m,
                          "corners_px": None if m.corners_px is None else m.corners_px.tolist(),
                          "top_mask": m.top_mask})
        if m.status != Status.OK:  # no position unless it is sound (types.Target's contract)
            return t
        t.centre_cam_m, t.yaw_cam_rad, t.footprint_m, t.sigma_m = m.centre_cam_m, m.yaw_cam_rad, m.footprint_m, m.sigma_m
        if self.T_base_cam is not None:
            R, tr = self.T_base_cam[:3, :3], self.T_base_cam[:3, 3]
            t.centre_base_m = R @ m.centre_cam_m + tr
            ax = R @ m.long_axis_cam
            t.yaw_base_rad = yaw_mod(math.atan2(ax[1], ax[0]), symmetry_rad(*m.footprint_m))
            t.top_height_m = float(t.centre_base_m[2])
        return t


#: How many times ``size_tolerance_mm`` a target's footprint may miss the size model's size and
#: still be that size where the model is sure (``size_model_loose``; chosen on the tuning renders).
LOOSE_TOLERANCE = 2.0

#: The footprint tolerance (mm) that sizes any footprint (:meth:`BrickLocator._free_unknown`).
FREE_TOLERANCE_MM = 1000.0

#: A piece at most a brick's height below a touching one, of one colour or plastic with it, smaller
#: and at most this share of its brightness, is its shaded side (:func:`fragment_pairs`).
SIDE_SHADE = 0.7


def fragment_pairs(targets: list, band_m: float, image: Optional[np.ndarray] = None) -> list:
    """Pairs (a, b) of targets that may be pieces of one brick, nearest in height first: masks
    touching (within one pixel), both measured (a top height above the floor), their tops within
    ``band_m`` of each other, and one colour; or, with ``image`` (the BGR view the masks are of),
    two colours of one plastic lit and in shade (their pixels' median chromaticities,
    :func:`rapnet.perception.colour.chromaticity`, within ``PLASTIC_CHROMATICITY``: a brick's shaded
    side classed as the darker colour beside its lit top, dark red beside bright red). With
    ``image``, a piece lower than the other by more than ``band_m`` but at most a brick's height
    pairs too where it is the smaller and at most ``SIDE_SHADE`` of the other's brightness (the
    median sum of its channels): the side the camera sees below a top, in shade; measured alone,
    the top loses the side the localisation takes off its outline."""
    import cv2

    from rapnet.perception.colour import chromaticity, same_plastic

    pairs = []
    kern = np.ones((3, 3), np.uint8)
    med: dict[int, np.ndarray] = {}

    lum: dict[int, float] = {}

    def plastic(t):  # only the pixels of masks that a pair of two colours asks about
        if id(t) not in med:
            med[id(t)] = np.median(chromaticity(image[t.detection.mask]), axis=0)
        return med[id(t)]

    def brightness(t):  # only of masks that a pair a brick's height apart asks about
        if id(t) not in lum:
            lum[id(t)] = float(np.median(image[t.detection.mask].astype(np.float32).sum(axis=-1)))
        return lum[id(t)]

    for i, a in enumerate(targets):
        ha = a.extra.get("height_above_floor_m")
        if ha is None or a.detection.mask is None or a.detection.colour == "unknown":
            continue
        grown = None
        for b in targets[i + 1:]:
            hb = b.extra.get("height_above_floor_m")
            if hb is None or b.detection.mask is None or b.detection.colour == "unknown":
                continue
            if b.detection.colour != a.detection.colour and image is None:
                continue
            apart = abs(ha - hb) > band_m   # then only as a shaded side below its top
            if apart and (image is None or abs(ha - hb) > BRICK_H_M):
                continue
            if grown is None:
                grown = cv2.dilate(a.detection.mask.astype(np.uint8), kern).astype(bool)
            if not (grown & b.detection.mask).any():
                continue
            if apart and not _shaded_side(*((a, b) if ha < hb else (b, a)), brightness):
                continue
            if b.detection.colour != a.detection.colour and not same_plastic(plastic(a), plastic(b)):
                continue
            pairs.append((abs(ha - hb), a, b))
    return [(a, b) for _, a, b in sorted(pairs, key=lambda p: p[0])]


#: Share of the gap between two pieces (their hull less the pieces) that higher targets must
#: cover for the pieces to count as one brick parted by another lying across it (:func:`hidden_pairs`).
HIDDEN_COVER = 0.7


def hidden_pairs(targets: list, band_m: float) -> list:
    """Pairs (a, b, hull) of targets that may be the two visible ends of one brick with another
    lying across its middle: one colour, tops within ``band_m`` of each other, masks apart (more
    than two pixels), and the gap between them (``hull``, their masks' convex hull, less the masks
    grown by two pixels) at least ``HIDDEN_COVER`` covered by the masks of targets whose tops lie
    at least half a brick's height higher. Nearest in height first."""
    import cv2

    from rapnet.perception.detect import _hull

    kern = np.ones((5, 5), np.uint8)
    known = [t for t in targets if t.detection.mask is not None and t.detection.colour != "unknown"
             and t.extra.get("height_above_floor_m") is not None]
    pairs = []
    for i, a in enumerate(known):
        ha = a.extra["height_above_floor_m"]
        grown = None
        for b in known[i + 1:]:
            hb = b.extra["height_above_floor_m"]
            if b.detection.colour != a.detection.colour or abs(ha - hb) > band_m:
                continue
            if grown is None:
                grown = cv2.dilate(a.detection.mask.astype(np.uint8), kern).astype(bool)
            if (grown & b.detection.mask).any():
                continue   # touching: _merge_fragments' case
            union = a.detection.mask | b.detection.mask
            if not _in_line(a.detection.mask, b.detection.mask, union):
                continue
            hull = _hull(union)
            gap = hull & ~cv2.dilate(union.astype(np.uint8), kern).astype(bool)
            if gap.sum() < 6:
                continue
            top = max(ha, hb) + BRICK_H_M / 2
            over = np.zeros_like(gap)
            for c in known:
                if c is not a and c is not b and c.extra["height_above_floor_m"] >= top:
                    over |= c.detection.mask
            if (gap & over).sum() >= HIDDEN_COVER * gap.sum():
                pairs.append((abs(ha - hb), a, b, hull))
    return [(a, b, h) for _, a, b, h in sorted(pairs, key=lambda p: p[0])]


def relabelled(t, size: str, p: float):
    """A located target ``t`` with the size model's ``size`` (probability ``p``) in place of the
    rule's, which its footprint does not fit: its measurement (centre, yaw, footprint) stays the
    footprint's, with a doubt that says so, and the rule's size in ``extra['size_rule']``."""
    why = (f"the size model takes it for a {size} (p {p:.2f}), which its footprint does not fit; "
           f"its position is that of the footprint, fitted as a {t.detection.size}")
    return dataclasses.replace(t, detection=dataclasses.replace(t.detection, size=size),
                               doubt=t.doubt or why, extra={**t.extra, "size_rule": t.detection.size})


#: The two ends of one brick are about as wide across it, and in line (:func:`_in_line`).
END_WIDTH_RATIO = 0.6


def _in_line(a: np.ndarray, b: np.ndarray, union: np.ndarray) -> bool:
    """Whether masks ``a`` and ``b`` may be the two ends of one brick: across the long side of
    their union's minimum-area rectangle, each spans at least ``END_WIDTH_RATIO`` of the other's
    width and of the width both share (a brick's end and a strip of wall or floor beside it do not)."""
    import cv2

    (_, (w, h), ang) = cv2.minAreaRect(np.argwhere(union)[:, ::-1].astype(np.float32))
    t = math.radians(ang + (90.0 if w >= h else 0.0))   # across the rectangle's long side
    across = np.array([math.cos(t), math.sin(t)])

    def span(m):
        q = np.argwhere(m)[:, ::-1] @ across
        return float(np.percentile(q, 5)), float(np.percentile(q, 95)) + 1.0

    (a0, a1), (b0, b1) = span(a), span(b)
    wa, wb = a1 - a0, b1 - b0
    shared = min(a1, b1) - max(a0, b0)
    return min(wa, wb) >= END_WIDTH_RATIO * max(wa, wb) and shared >= END_WIDTH_RATIO * min(wa, wb)


def _shaded_side(low, high, brightness) -> bool:
    """Whether ``low`` may be the shaded side below ``high``'s top: smaller, and at most
    ``SIDE_SHADE`` of its ``brightness`` (target -> median sum of its pixels' channels)."""
    if low.detection.mask.sum() >= high.detection.mask.sum():
        return False
    return brightness(low) <= SIDE_SHADE * brightness(high)


#: Gains from the located bricks count a brick this many sigma or more from every colour as no
#: plastic (:func:`recoloured`; the detector's first estimate over all its blobs allows 3).
SURE_BALANCE_CAP = 2.0
#: A located brick whose ``none`` the size model gives at least this (more likely no brick than a
#: brick) does not set the frame's gains (:func:`colour_inputs`).
SURE_NONE_P = 0.5


@dataclass
class ColourInputs:
    """What the colour classifier reads of each located target of a known colour
    (:func:`colour_inputs`): the frame's gains and, per target, its top and side under them."""

    targets: list             # the targets read (a known colour and a mask)
    gains: np.ndarray         # (3,) B, G, R
    top_lab: np.ndarray       # (N, 3) Lab of each top face's median colour under the gains
    side_lab: np.ndarray      # (N, 3) the same of the rest of its mask
    clipped: np.ndarray       # (N, 3) bool, the top's raw channels the sensor clipped


def colour_inputs(targets: list, image: np.ndarray, config: PerceptionConfig) -> Optional[ColourInputs]:
    """The classifier's inputs for the located targets of a known colour, under the camera gains
    of the bricks located for sure; None where fewer than ``BALANCE_MIN_OBJECTS`` targets are
    sure or the config balances nothing.

    The detector estimates the frame's gains (:func:`~rapnet.perception.colour.palette_gains`)
    from all its blobs: distractors, pieces of tray walls and blobs of two bricks among them.
    Located as one known brick (status ``ok``), a blob is far likelier a brick of one plastic;
    the gains from the top faces of those alone, with a tighter cap on how far an object may
    pull, name more colours right; of those, one the size model takes more likely for no brick
    (``extra['size_model_none_p']`` at least ``SURE_NONE_P``), or sized only with a looser
    tolerance (``extra['size_loose']``, :meth:`BrickLocator._loose_unknown`), is left out of the gains too. A target's top face is the localisation's (the mask's pixels
    on the fitted top plane, ``extra['top_mask']``), or its whole mask where there is none; the
    rest of the mask is its side (:func:`_top_and_side`).
    """
    from rapnet.perception.colour import BALANCE_MIN_OBJECTS, balanced_lab, clipped_channels, palette_gains

    known = [t for t in targets if t.detection.mask is not None and t.detection.colour != "unknown"
             and t.detection.mask.any()]
    sure = [t.status == Status.OK and t.extra.get("size_model_none_p", 0.0) < SURE_NONE_P
            and not t.extra.get("size_loose") for t in known]
    if config.balance_prior is None or sum(sure) < BALANCE_MIN_OBJECTS:
        return None
    top, side = (np.array(v) for v in zip(*[_top_and_side(t, image) for t in known]))
    gains = palette_gains(top[sure], list(config.colours), float(config.balance_prior), cap_sigma=SURE_BALANCE_CAP)
    return ColourInputs(known, gains, balanced_lab(top, gains), balanced_lab(side, gains), clipped_channels(top))


def recoloured(targets: list, image: np.ndarray, config: PerceptionConfig, rig: Optional[Rig] = None) -> np.ndarray:
    """Decide the targets' colours again under the camera gains of the bricks located for sure
    (:func:`colour_inputs`): each target of a known colour takes the colour nearest its top face
    (where one is within ``max_colour_distance``), the classifier reading its side and the top's
    clipped channels beside it (:class:`~rapnet.perception.colour.ColourClassifier`); its size
    and pose stay. With the config's colour model and the ``rig``, a located target then takes the
    plastic of the model's and the classifier's opinions pooled (``colour_model_weight``), or the
    plastic the model names where that differs with at least ``colour_model_confidence``
    (:func:`_colour_opinion`).

    Returns the gains (B, G, R; ones where fewer than ``BALANCE_MIN_OBJECTS`` targets are sure,
    or the config balances nothing), and changes ``targets`` in place.
    """
    inputs = colour_inputs(targets, image, config)
    if inputs is None:
        return np.ones(3)
    named = []
    for t, near in zip(inputs.targets, classifier_names(inputs, config)):
        if near is not None:
            t.detection.colour, t.detection.score = near
        named.append(near is not None)
    if config.colour_model is not None and rig is not None:
        _colour_opinion(inputs, named, image, config, rig)
    return inputs.gains


def _colour_opinion(inputs: "ColourInputs", named: list, image: np.ndarray, config: PerceptionConfig, rig: Rig) -> None:
    """The colour model's second opinion (:mod:`~rapnet.perception.colour_model`) on the located
    targets among ``inputs`` whose colour the Gaussians let the classifier name (``named``).

    With ``colour_model_weight`` w and a colour classifier, each such target takes the plastic
    of the two opinions pooled (:func:`pooled_colour`: the model's probabilities p to the power
    w times the classifier's q to the power 1 - w, normalised); else one the model gives another
    plastic with at least ``colour_model_confidence`` takes it. Pooled, a target's score is its
    plastic's share of the pooled opinions. A target whose plastic changed keeps the classifier's
    in ``extra['colour_classifier']``; every one the model saw keeps the model's probability of
    its final colour in ``extra['colour_model_p']``."""
    model, w = config.colour_model, config.colour_model_weight
    pooled = config.colour_classifier is not None and w is not None
    index, probs, q = colour_opinions(inputs, named, image, config, rig, classifier=pooled)
    for n, (i, p) in enumerate(zip(index, probs)):
        t = inputs.targets[i]
        rule = colour_rule(p, None if q is None else q[n], w, config.colour_model_confidence)
        if rule is not None:
            k, score = rule
            if pooled:
                t.detection.score = score   # the decision's probability, whichever plastic it is
            if model.classes[k] != t.detection.colour:
                t.extra["colour_classifier"] = t.detection.colour
                t.detection.colour, t.detection.score = model.classes[k], score
        if t.detection.colour in model.classes:
            t.extra["colour_model_p"] = float(p[model.classes.index(t.detection.colour)])


def classifier_names(inputs: "ColourInputs", config: PerceptionConfig) -> list:
    """Per target of ``inputs``: the colour classifier's plastic and its probability
    (:func:`~rapnet.perception.detect.nearest_colour`), or None where the top is unlit or the
    Gaussians put it beyond ``max_colour_distance`` of every colour (its colour then stays)."""
    from rapnet.perception.detect import UNLIT_L, nearest_colour

    return [None if lab[0] < UNLIT_L else nearest_colour(lab, config, side_lab, clipped)
            for lab, side_lab, clipped in zip(inputs.top_lab, inputs.side_lab, inputs.clipped)]


def colour_opinions(inputs: "ColourInputs", named: list, image: np.ndarray, config: PerceptionConfig,
                    rig: Rig, classifier: bool = True) -> tuple[list, np.ndarray, Optional[np.ndarray]]:
    """Both opinions on the targets of ``inputs`` that ``named`` marks and the colour model can
    read: their indices in ``inputs.targets``, the model's probabilities (n, plastics) and the
    classifier's in the model's order of plastics (None without a classifier, or where
    ``classifier`` is False: a rule that does not read them)."""
    from rapnet.perception.colour_model import target_colour_inputs

    model, clf = config.colour_model, config.colour_classifier
    index, images, scalars = target_colour_inputs(inputs, image, rig, only=named)
    if not index:
        return [], np.zeros((0, len(model.classes)), np.float32), None
    probs = model.probabilities(images, scalars, flips=config.crop_model_flips)
    q = None
    if clf is not None and classifier:
        order = [clf.names.index(c) for c in model.classes]   # the classifier's columns in the model's order
        q = clf.probabilities(np.asarray(inputs.top_lab[index], np.float32), inputs.side_lab[index],
                              inputs.clipped[index])[:, order]
    return index, probs, q


#: Below this, an opinion's probability counts as this much (:func:`pooled_colour`): one opinion
#: that rules a plastic out cannot veto it alone.
POOL_FLOOR = 1e-6


def colour_rule(p: np.ndarray, q: Optional[np.ndarray], weight: Optional[float],
                confidence: float) -> Optional[tuple[int, float]]:
    """The colour model's say in a target's plastic, from its probabilities ``p`` and the
    classifier's ``q`` (the same plastics, in the same order): the index of the plastic and its
    score. Pooled (:func:`pooled_colour`) where ``weight`` and ``q`` are given; else the model's
    most likely plastic where it has at least ``confidence``, and None below it (the
    classifier's plastic stands)."""
    if weight is not None and q is not None:
        return pooled_colour(p, q, weight)
    k = int(np.argmax(p))
    return (k, float(p[k])) if p[k] >= confidence else None


def pooled_colour(p: np.ndarray, q: np.ndarray, weight: float) -> tuple[int, float]:
    """The plastic of two opinions pooled (a weighted product of experts): the index of the
    largest of ``p`` ** ``weight`` * ``q`` ** (1 - ``weight``), and its share of their sum.
    ``p`` and ``q`` are probabilities over the same plastics, in the same order."""
    s = weight * np.log(np.maximum(p, POOL_FLOOR)) + (1.0 - weight) * np.log(np.maximum(q, POOL_FLOOR))
    e = np.exp(s - s.max())
    k = int(np.argmax(e))
    return k, float(e[k] / e.sum())


def top_face(t) -> np.ndarray:
    """bool (H, W): the pixels whose colour is a target's top face's: its localised top face
    (``extra['top_mask']``) within its mask, or the whole mask without one of at least
    ``MIN_FACE_PX`` pixels."""
    from rapnet.perception.colour import MIN_FACE_PX

    mask = t.detection.mask
    top = t.extra.get("top_mask")
    return mask if top is None or int((top & mask).sum()) < MIN_FACE_PX else top & mask


def _top_and_side(t, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The median BGR of a target's top face (:func:`top_face`) and of its sides
    (:func:`~rapnet.perception.colour.top_and_side`)."""
    from rapnet.perception.colour import top_and_side

    return top_and_side(image, top_face(t), t.detection.mask)


def _heights_agree(m, mask: np.ndarray, height: np.ndarray, cfg: PerceptionConfig) -> bool:
    """Whether the measured top lies within ``top_band_mm`` + ``step_mm`` of the detection
    disparity's top (80th percentile of its heights above the floor inside ``mask``)."""
    if m.height_above_floor_m is None:
        return True
    h = height[mask]
    h = h[np.isfinite(h)]
    if len(h) < 12:
        return True
    return abs(m.height_above_floor_m - float(np.percentile(h, 80))) <= cfg.mm("top_band_mm") + cfg.mm("step_mm")
