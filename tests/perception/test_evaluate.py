"""Ground truth of rendered bins and the precision/recall matching."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rapnet.errors import DatasetError
from rapnet.perception.evaluate import (GroundTruth, box_iou, evaluate_detector, ground_truth, ground_truth_from,
                                        iou_matrix, match_detections)
from rapnet.perception.types import Detection
from rapnet.roi import Box

SCENE = Path(__file__).resolve().parents[2] / "rapnet" / "data" / "bin_scene" / "000000"


def test_ground_truth_from_ids():
    ids = np.zeros((10, 12), np.uint16)
    ids[1:4, 2:7] = 3
    ids[6:8, 0:2] = 4
    ids[0, 11] = 2
    objs = [{"id": 2, "class": "tray"}, {"id": 3, "class": "brick_2x4", "colour": "white"},
            {"id": 4, "class": "brick_1x2", "colour": "lime"}]
    g = ground_truth_from(ids, objs)
    assert [(x.box, x.colour, x.size, x.pixels) for x in g] == [
        (Box(2, 1, 5, 3), "white", "2x4", 15), (Box(0, 6, 2, 2), "lime", "1x2", 4)]
    assert len(ground_truth_from(ids, objs, min_pixels=5)) == 1


def test_ground_truth_of_the_bundled_scene():
    g = ground_truth(SCENE)
    assert len(g) == 27 and all(x.size in ("1x2", "1x4", "2x2", "2x4", "2x6") for x in g)
    with pytest.raises(DatasetError, match="masks.png"):
        ground_truth(SCENE.parent)


def test_iou():
    a, b = Box(0, 0, 10, 10), Box(5, 0, 10, 10)
    assert box_iou(a, b) == pytest.approx(50 / 150) and box_iou(a, Box(20, 20, 2, 2)) == 0.0
    assert iou_matrix([a], [a, b])[0].tolist() == pytest.approx([1.0, 50 / 150])


def test_matching_counts():
    g = [GroundTruth(Box(0, 0, 10, 10), "white", "2x2", 100), GroundTruth(Box(20, 0, 10, 10), "lime", "2x2", 100),
         GroundTruth(Box(40, 0, 10, 10), "tan", "2x2", 100)]
    d = [Detection(Box(0, 0, 10, 10), "white", score=0.9), Detection(Box(1, 0, 10, 10), "white", score=0.5),  # duplicate
         Detection(Box(20, 0, 10, 10), "tan", score=0.8), Detection(Box(70, 0, 5, 5), "tan", score=0.7)]
    r = match_detections(d, g, 0.5, 60)
    assert (r.tp, r.fp, r.fn) == (2, 2, 1) and r.precision == 0.5 and r.recall == pytest.approx(2 / 3)
    c = match_detections(d, g, 0.5, 60, colour=True)
    assert (c.tp, c.fp, c.fn) == (1, 3, 2)


class _Oracle:
    """Detects the ground truth itself (and one false box): P and R are known."""

    def detect(self, image, disparity=None):
        return [Detection(g.box, g.colour, score=1.0) for g in ground_truth(SCENE)] + [Detection(Box(0, 0, 5, 5), "x")]


def test_evaluate_detector_on_an_oracle():
    e = evaluate_detector(_Oracle(), [SCENE], min_pixels=60)
    n = len(ground_truth(SCENE, 60))
    assert e["boxes"]["tp"] == n and e["boxes"]["fp"] == 1 and e["boxes"]["recall"] == 1.0
    assert e["boxes"]["ignored"] == 27 - n and e["colour"]["tp"] == n
