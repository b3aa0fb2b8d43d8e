"""The shipped brick detector (rapnet/weights/bricks.onnx) end to end on the bundled bin.

The bundled scene (render seed 4) is none of the training renders (seeds 31, 32, 33).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from rapnet.io.images import read_image
from rapnet.perception.evaluate import evaluate_detector, ground_truth, iou_matrix, read_instances
from rapnet.perception.registry import build_detector, list_detectors

REPO = Path(__file__).resolve().parents[2]
SCENE = REPO / "rapnet" / "data" / "bin_scene" / "000000"


def test_listed_and_small():
    assert "onnx:bricks" in list_detectors()
    assert (REPO / "rapnet" / "weights" / "bricks.onnx").stat().st_size < 2_000_000


def test_finds_the_bricks_of_the_bundled_bin():
    det = build_detector("onnx:bricks")
    e = evaluate_detector(det, [SCENE], iou=0.5, min_pixels=60)
    # measured at shipping: P 0.59, R 0.74 (20 of 27 bricks), colour right for 17 of the 20
    assert e["boxes"]["recall"] >= 0.6 and e["boxes"]["precision"] >= 0.5, e
    found = det.detect(read_image(SCENE / "left.png"))
    assert all(d.mask is not None and d.mask.shape == (480, 640) for d in found)
    # the masks of matched detections lie on their bricks and cover a good part of them
    # (measured at shipping: 95 % of mask pixels on the brick, 53 % of its pixels covered)
    ids, _ = read_instances(SCENE)
    gts = ground_truth(SCENE, 60)
    M = iou_matrix([d.box for d in found], [g.box for g in gts])
    prec, cover = [], []
    for i, d in enumerate(found):
        j = int(np.argmax(M[i]))
        if M[i, j] >= 0.5:
            on = (d.mask & (ids == gts[j].id)).sum()
            prec.append(on / max(d.mask.sum(), 1))
            cover.append(on / gts[j].pixels)
    assert np.mean(prec) > 0.8 and np.mean(cover) > 0.35, (np.mean(prec), np.mean(cover))


def test_runs_without_torch():
    code = ("import sys; from rapnet.perception import build_detector; from rapnet.io.images import read_image; "
            f"d = build_detector('onnx:bricks').detect(read_image({str(SCENE / 'left.png')!r})); "
            "assert d and 'torch' not in sys.modules, sorted(m for m in sys.modules if 'torch' in m)")
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                       env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr
