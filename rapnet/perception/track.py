"""Detect once, then follow each brick with an OpenCV tracker; re-detect when needed.

:class:`MultiTracker` holds one OpenCV tracker (CSRT or KCF, from the contrib build) per
target and keeps each target's id across frames. It runs the detector (any
:class:`~rapnet.perception.types.Detector`) on the first frame and again

* when a tracker fails (the target becomes ``Status.LOST`` and the same frame is re-detected),
* on drift: a tracked box whose area changes by more than ``max_scale_change`` or whose
  centre jumps more than ``max_shift_px`` in one frame,
* every ``redetect_every`` frames (0: never on a schedule),
* when asked (:meth:`MultiTracker.request_redetect`).

A re-detection is associated with the targets by IoU (Hungarian assignment, optionally
only between detections and targets of one colour): matched targets take the detected
box and restart their tracker, new detections become new targets, and targets the
detector no longer finds become ``LOST``. A lost target keeps its id for
``max_lost_frames`` frames; its tracker, while it still reports success, keeps moving
its box, so a brick the detector missed once, or that reappears where it was, gets its
id back at the next re-detection that finds it.

Every frame returns a :class:`TrackFrame`: the targets (positions unset: localisation
fills them) and :class:`StageTimings` (seconds spent detecting, tracking, re-detecting).
Measured with ``python -m rapnet.bench.tracking --detector onnx:bricks`` (the bundled
640x480 bin shifted 1 px a frame, 27 brick boxes, one OpenCV thread, 2 shared cores at
load 5.7-6.3, two runs): KCF 1.8-3.5 ms per box and frame (corner error 1.5 px mean,
2.2 max: it reports one frame late), CSRT 51-68 ms (0.75 px mean, 5 px max). With the
detector's 34 detections and re-detection every 10 frames a KCF frame cost 44-84 ms,
a CSRT frame 1.5-1.7 s: track with KCF, re-detect to correct it.
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from rapnet.errors import ConfigError, ShapeError
from rapnet.perception.evaluate import iou_matrix
from rapnet.perception.types import Detection, Detector, Status, Target
from rapnet.roi import Box

__all__ = ["TrackConfig", "load_track_config", "StageTimings", "TrackFrame", "MultiTracker", "create_tracker",
           "associate", "TRACK_CONFIG_DIR"]

_FACTORIES = {"csrt": "TrackerCSRT_create", "kcf": "TrackerKCF_create"}
TRACK_CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs" / "track"


@dataclass(frozen=True)
class TrackConfig:
    """Tracking settings (pixels and frames).

    Attributes:
        tracker: ``'csrt'`` (accurate, scales) or ``'kcf'`` (faster, fixed size).
        redetect_every: run the detector every this many frames (0: only on loss, drift
            or request).
        match_iou: least IoU for a detection to continue a target.
        match_colour: associate only detections and targets of the same colour.
        max_scale_change: drift when a box's area changes by more than this fraction in a frame.
        max_shift_px: drift when a box's centre moves more than this in a frame.
        max_lost_frames: frames a lost target is kept (for re-association) before it is dropped.
    """

    tracker: str = "kcf"
    redetect_every: int = 30
    match_iou: float = 0.3
    match_colour: bool = True
    max_scale_change: float = 0.5
    max_shift_px: float = 40.0
    max_lost_frames: int = 30

    def __post_init__(self) -> None:
        if self.tracker not in _FACTORIES:
            raise ConfigError(f"track.tracker must be one of {sorted(_FACTORIES)}, got {self.tracker!r}")
        if int(self.redetect_every) < 0 or int(self.max_lost_frames) < 0:
            raise ConfigError("track: redetect_every and max_lost_frames must be >= 0")
        if not 0.0 < self.match_iou <= 1.0 or not self.max_scale_change > 0 or not self.max_shift_px > 0:
            raise ConfigError(f"track: need 0 < match_iou <= 1, max_scale_change > 0, max_shift_px > 0, got "
                              f"{self.match_iou}, {self.max_scale_change}, {self.max_shift_px}")


def load_track_config(name_or_path: str | os.PathLike = "default", **overrides) -> TrackConfig:
    """A :class:`TrackConfig` from ``rapnet/configs/track/<name>.yaml`` or a YAML file;
    ``overrides`` (not None) replace its keys. ConfigError for unknown keys or bad values."""
    from rapnet.config_build import build_dataclass
    from rapnet.io.yamlfile import read_yaml_mapping

    p = Path(name_or_path)
    if not p.suffix:
        p = TRACK_CONFIG_DIR / f"{name_or_path}.yaml"
    if not p.is_file():
        known = ", ".join(sorted(q.stem for q in TRACK_CONFIG_DIR.glob("*.yaml")))
        raise ConfigError(f"tracking config {str(name_or_path)!r} not found (known: {known}, or a YAML path)")
    raw = read_yaml_mapping(p, ConfigError, "a tracking config", empty_ok=True)
    raw.update({k: v for k, v in overrides.items() if v is not None})
    return build_dataclass(TrackConfig, raw, str(p))


def create_tracker(kind: str):
    """A new OpenCV tracker (``'csrt'`` or ``'kcf'``), from ``cv2`` or ``cv2.legacy``.

    Raises:
        ConfigError: unknown kind, or an OpenCV build without the contrib trackers.
    """
    import cv2

    if kind not in _FACTORIES:
        raise ConfigError(f"unknown tracker {kind!r}; known: {sorted(_FACTORIES)}")
    for mod in (cv2, getattr(cv2, "legacy", None)):
        make = getattr(mod, _FACTORIES[kind], None) if mod is not None else None
        if make is not None:
            return make()
    raise ConfigError(f"this OpenCV ({cv2.__version__}) has no {kind.upper()} tracker: install "
                      f"opencv-contrib-python(-headless)")


@dataclass
class StageTimings:
    """Seconds one frame spent per stage; ``redetect_reason`` says why it re-detected."""

    frame: int
    detect_s: float = 0.0
    track_s: float = 0.0
    redetect_s: float = 0.0
    redetect_reason: str = ""
    tracked: int = 0

    @property
    def total_s(self) -> float:
        return self.detect_s + self.track_s + self.redetect_s


@dataclass
class TrackFrame:
    """The result of one frame: its targets (OK and LOST) and its timings."""

    targets: list[Target]
    timings: StageTimings


def associate(a: Sequence[Box], b: Sequence[Box], min_iou: float,
              allowed: Optional[np.ndarray] = None) -> list[tuple[int, int]]:
    """Pairs (i, j) of boxes ``a[i]``, ``b[j]`` maximising the summed IoU (Hungarian), each
    with IoU >= ``min_iou``; ``allowed`` (len(a), len(b)) bool forbids pairs where False."""
    from scipy.optimize import linear_sum_assignment

    if not len(a) or not len(b):
        return []
    iou = iou_matrix(a, b)
    if allowed is not None:
        iou = np.where(allowed, iou, 0.0)
    rows, cols = linear_sum_assignment(-iou)
    return [(int(i), int(j)) for i, j in zip(rows, cols) if iou[i, j] >= min_iou]


@dataclass
class _Track:
    id: int
    detection: Detection
    box: Box
    tracker: object = None
    status: Status = Status.OK
    reason: str = ""
    lost_frames: int = 0
    age: int = 0
    source: str = "detect"
    extra: dict = field(default_factory=dict)


def _clip_box(x: float, y: float, w: float, h: float, W: int, H: int) -> Optional[Box]:
    x0, y0 = max(0, int(round(x))), max(0, int(round(y)))
    x1, y1 = min(W, int(round(x + w))), min(H, int(round(y + h)))
    return Box(x0, y0, x1 - x0, y1 - y0) if x1 - x0 >= 2 and y1 - y0 >= 2 else None


class MultiTracker:
    """Detect, track and re-detect bricks over a sequence of left images.

    Args:
        detector: anything with ``detect(image) -> Sequence[Detection]``.
        config: a :class:`TrackConfig`.
    """

    def __init__(self, detector: Detector, config: Optional[TrackConfig] = None) -> None:
        self.detector, self.config = detector, config or TrackConfig()
        create_tracker(self.config.tracker)  # fail now, not on the first frame
        self.reset()

    def reset(self) -> None:
        """Forget every target; the next frame detects afresh (ids restart at 1)."""
        self._tracks: list[_Track] = []
        self._next_id, self._frame, self._last_detect = 1, -1, None
        self._requested = False
        self.history: list[StageTimings] = []

    def request_redetect(self) -> None:
        """Run the detector on the next frame."""
        self._requested = True

    # -- stages ---------------------------------------------------------------------------------
    def _start(self, t: _Track, image: np.ndarray) -> None:
        t.tracker = create_tracker(self.config.tracker)
        b = t.box
        t.tracker.init(image, (b.x, b.y, b.w, b.h))

    def _track(self, image: np.ndarray) -> str:
        """Update every OK track; returns why a re-detection is needed ('' if none)."""
        H, W = image.shape[:2]
        cfg, reason = self.config, ""
        for t in self._tracks:
            if t.tracker is None:
                continue
            ok, r = t.tracker.update(image)
            box = _clip_box(*r, W, H) if ok else None
            if box is None:
                was_ok, t.tracker = t.status == Status.OK, None
                t.status, t.reason = Status.LOST, "the tracker lost it" if not ok else "it left the image"
                reason = reason or ("lost" if was_ok else "")
                continue
            ratio = (box.w * box.h) / float(t.box.w * t.box.h)
            shift = np.hypot(box.x + box.w / 2 - t.box.x - t.box.w / 2, box.y + box.h / 2 - t.box.y - t.box.h / 2)
            if (abs(np.log(ratio)) > np.log1p(cfg.max_scale_change) or shift > cfg.max_shift_px) and t.status == Status.OK:
                reason = reason or "drift"
            t.box, t.source = box, "track"
            t.detection = dataclasses.replace(t.detection, box=box, mask=None)
        return reason

    def _redetect(self, image: np.ndarray) -> None:
        dets = list(self.detector.detect(image))
        alive = [t for t in self._tracks]
        allowed = None
        if self.config.match_colour:
            allowed = np.array([[t.detection.colour == d.colour or "unknown" in (t.detection.colour, d.colour)
                                 for d in dets] for t in alive], bool).reshape(len(alive), len(dets))
        pairs = associate([t.box for t in alive], [d.box for d in dets], self.config.match_iou, allowed)
        matched_t, matched_d = {i for i, _ in pairs}, {j for _, j in pairs}
        for i, j in pairs:
            t = alive[i]
            t.detection, t.box, t.status, t.reason, t.lost_frames, t.source = dets[j], dets[j].box, Status.OK, "", 0, "detect"
            self._start(t, image)
        for i, t in enumerate(alive):
            if i not in matched_t and t.status == Status.OK:
                # its tracker (if alive) keeps following it: a detector that misses a brick
                # once does not cost the brick its id
                t.status, t.reason = Status.LOST, "the detector no longer finds it"
        for j, d in enumerate(dets):
            if j not in matched_d:
                t = _Track(self._next_id, d, d.box)
                self._next_id += 1
                self._start(t, image)
                self._tracks.append(t)
        self._last_detect = self._frame

    # -- the frame loop ---------------------------------------------------------------------------
    def update(self, image: np.ndarray) -> TrackFrame:
        """Process the next frame (BGR uint8 H x W x 3, the left rectified image)."""
        a = np.asarray(image)
        if a.ndim not in (2, 3) or a.size == 0 or a.dtype != np.uint8:
            raise ShapeError(f"expected a uint8 image (H, W[, 3]), got {a.dtype} {a.shape}")
        self._frame += 1
        tm = StageTimings(self._frame)
        cfg = self.config
        if self._last_detect is None:
            t0 = time.perf_counter()
            self._redetect(a)
            tm.detect_s = time.perf_counter() - t0
        else:
            t0 = time.perf_counter()
            reason = self._track(a)
            tm.track_s = time.perf_counter() - t0
            tm.tracked = sum(t.status == Status.OK for t in self._tracks)
            if self._requested:
                reason = "requested"
            elif not reason and cfg.redetect_every and self._frame - self._last_detect >= cfg.redetect_every:
                reason = "scheduled"
            if reason:
                t0 = time.perf_counter()
                self._redetect(a)
                tm.redetect_s, tm.redetect_reason = time.perf_counter() - t0, reason
        self._requested = False
        for t in self._tracks:
            t.age += 1
            t.lost_frames = t.lost_frames + 1 if t.status == Status.LOST else 0
        self._tracks = [t for t in self._tracks if t.lost_frames <= cfg.max_lost_frames]
        self.history.append(tm)
        return TrackFrame([self._target(t) for t in self._tracks], tm)

    @staticmethod
    def _target(t: _Track) -> Target:
        return Target(t.id, t.detection, t.status, t.reason,
                      extra={"source": t.source, "age": t.age, "lost_frames": t.lost_frames})

    @property
    def targets(self) -> list[Target]:
        """The current targets (as the last :meth:`update` returned them)."""
        return [self._target(t) for t in self._tracks]
