"""Ground-truth bricks of rendered bins, and precision/recall of a detector against them.

A rendered sample (``rapnet render --family bin``) holds ``masks.png`` (uint16 instance
ids, 0 = none) and ``objects.json`` (per id: ``class`` such as ``brick_2x4``, ``colour``,
visible ``pixels``). A brick's ground-truth box is the box of its *visible* pixels.

Matching is greedy by score at IoU >= ``iou`` (as PASCAL VOC): a detection matched to a
required brick is a true positive, one matched to a brick with fewer than
``min_pixels`` visible pixels (mostly hidden) is ignored (neither TP nor FP, as COCO's
crowd regions), any other detection is a false positive; required bricks left unmatched
are misses. With ``colour=True`` a match also needs the right colour.

>>> from rapnet.roi import Box
>>> g = [GroundTruth(Box(0, 0, 10, 10), "white", "2x2", 100), GroundTruth(Box(30, 0, 8, 8), "lime", "1x2", 5)]
>>> d = [Detection(Box(1, 0, 10, 10), "white", score=0.9), Detection(Box(30, 0, 8, 8), "lime", score=0.8)]
>>> r = match_detections(d, g, iou=0.5, min_pixels=20)
>>> r.tp, r.fp, r.fn, r.ignored
(1, 0, 0, 1)
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Optional, Sequence

import numpy as np

from rapnet.errors import DatasetError
from rapnet.perception.types import Detection
from rapnet.roi import Box

__all__ = ["GroundTruth", "MatchResult", "read_instances", "ground_truth", "ground_truth_from", "box_iou", "iou_matrix",
           "match_detections", "evaluate_detector"]


@dataclass(frozen=True)
class GroundTruth:
    """One brick of a rendered sample: box of its visible pixels, colour, size, pixel count."""

    box: Box
    colour: str
    size: Optional[str]
    pixels: int
    id: int = 0


def read_instances(sample_dir: str | os.PathLike) -> tuple[np.ndarray, list[dict]]:
    """``masks.png`` (uint16 (H, W)) and ``objects.json`` of a rendered sample.

    Raises:
        DatasetError: either file is missing or unreadable.
    """
    import cv2

    d = Path(sample_dir)
    mp, op = d / "masks.png", d / "objects.json"
    if not mp.is_file() or not op.is_file():
        raise DatasetError(f"{d}: a rendered bin sample needs masks.png and objects.json "
                           f"(render one with rapnet render --family bin)")
    ids = cv2.imread(str(mp), cv2.IMREAD_UNCHANGED)
    if ids is None or ids.ndim != 2:
        raise DatasetError(f"{mp}: not a single-channel instance-id image")
    try:
        objects = json.loads(op.read_text())
    except ValueError as exc:
        raise DatasetError(f"{op}: not valid JSON ({exc})") from exc
    return ids, objects


def ground_truth(sample_dir: str | os.PathLike, min_pixels: int = 1) -> list[GroundTruth]:
    """The bricks of a rendered sample with at least ``min_pixels`` visible pixels."""
    ids, objects = read_instances(sample_dir)
    return ground_truth_from(ids, objects, min_pixels)


def ground_truth_from(ids: np.ndarray, objects: Sequence[dict], min_pixels: int = 1) -> list[GroundTruth]:
    """As :func:`ground_truth`, from an id image and its object list."""
    from scipy import ndimage

    bricks = {int(o["id"]): o for o in objects if str(o.get("class", "")).startswith("brick_")}
    slices = ndimage.find_objects(ids.astype(np.int32))
    counts = np.bincount(ids.ravel(), minlength=len(slices) + 1)
    out = []
    for i, o in sorted(bricks.items()):
        if i > len(slices) or slices[i - 1] is None or counts[i] < min_pixels:
            continue
        ys, xs = slices[i - 1]
        out.append(GroundTruth(Box(xs.start, ys.start, xs.stop - xs.start, ys.stop - ys.start),
                               str(o.get("colour", "unknown")), str(o["class"])[len("brick_"):], int(counts[i]), i))
    return out


def box_iou(a: Box, b: Box) -> float:
    """Intersection over union of two boxes (0 when disjoint)."""
    iw = min(a.x + a.w, b.x + b.w) - max(a.x, b.x)
    ih = min(a.y + a.h, b.y + b.h) - max(a.y, b.y)
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    return inter / float(a.w * a.h + b.w * b.h - inter)


def iou_matrix(a: Sequence[Box], b: Sequence[Box]) -> np.ndarray:
    """(len(a), len(b)) float64 IoUs."""
    if not len(a) or not len(b):
        return np.zeros((len(a), len(b)))
    A = np.array([[x.x, x.y, x.x + x.w, x.y + x.h] for x in a], np.float64)
    B = np.array([[x.x, x.y, x.x + x.w, x.y + x.h] for x in b], np.float64)
    iw = np.clip(np.minimum(A[:, None, 2], B[None, :, 2]) - np.maximum(A[:, None, 0], B[None, :, 0]), 0, None)
    ih = np.clip(np.minimum(A[:, None, 3], B[None, :, 3]) - np.maximum(A[:, None, 1], B[None, :, 1]), 0, None)
    inter = iw * ih
    area_a = (A[:, 2] - A[:, 0]) * (A[:, 3] - A[:, 1])
    area_b = (B[:, 2] - B[:, 0]) * (B[:, 3] - B[:, 1])
    return inter / (area_a[:, None] + area_b[None, :] - inter)


@dataclass
class MatchResult:
    """Counts of one or more images; ``precision``/``recall`` are NaN when undefined."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    ignored: int = 0
    ious: list = field(default_factory=list)

    def __iadd__(self, o: "MatchResult") -> "MatchResult":
        self.tp, self.fp, self.fn, self.ignored = self.tp + o.tp, self.fp + o.fp, self.fn + o.fn, self.ignored + o.ignored
        self.ious += o.ious
        return self

    @property
    def precision(self) -> float:
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else float("nan")

    @property
    def recall(self) -> float:
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else float("nan")

    def to_dict(self) -> dict:
        return {"tp": self.tp, "fp": self.fp, "fn": self.fn, "ignored": self.ignored,
                "precision": self.precision, "recall": self.recall,
                "mean_iou": float(np.mean(self.ious)) if self.ious else float("nan")}


def match_detections(dets: Sequence[Detection], gts: Sequence[GroundTruth], iou: float = 0.5,
                     min_pixels: int = 60, colour: bool = False) -> MatchResult:
    """Greedy matching of ``dets`` (best score first) to ``gts`` (see the module doc)."""
    order = sorted(range(len(dets)), key=lambda i: -dets[i].score)
    M = iou_matrix([dets[i].box for i in order], [g.box for g in gts])
    taken = np.zeros(len(gts), bool)
    res = MatchResult()
    for r, i in enumerate(order):
        cand = M[r].copy() if len(gts) else np.zeros(0)
        if colour and len(gts):
            cand[[g.colour != dets[i].colour for g in gts]] = 0.0
        cand[taken] = 0.0
        j = int(np.argmax(cand)) if len(cand) else -1
        if j < 0 or cand[j] < iou:
            res.fp += 1
            continue
        taken[j] = True
        if gts[j].pixels < min_pixels:
            res.ignored += 1
        else:
            res.tp += 1
            res.ious.append(float(cand[j]))
    res.fn = int(sum(1 for j, g in enumerate(gts) if not taken[j] and g.pixels >= min_pixels))
    return res


def evaluate_detector(detector, samples: Iterable[str | os.PathLike], iou: float = 0.5,
                      min_pixels: int = 60) -> dict:
    """Precision/recall of ``detector`` (a :class:`~rapnet.perception.types.Detector`) on
    rendered samples, class-agnostic (``boxes``) and with the colour (``colour``), and
    the mean detection time in seconds (``seconds_per_image``)."""
    import time

    from rapnet.io.images import read_image

    boxes, coloured, times, n = MatchResult(), MatchResult(), [], 0
    for s in samples:
        gts = ground_truth(s)
        img = read_image(Path(s) / "left.png")
        t0 = time.perf_counter()
        dets = list(detector.detect(img))
        times.append(time.perf_counter() - t0)
        boxes += match_detections(dets, gts, iou, min_pixels)
        coloured += match_detections(dets, gts, iou, min_pixels, colour=True)
        n += 1
    if not n:
        raise DatasetError("no samples to evaluate on")
    return {"images": n, "iou": iou, "min_pixels": min_pixels, "boxes": boxes.to_dict(),
            "colour": coloured.to_dict(), "seconds_per_image": float(np.median(times))}
