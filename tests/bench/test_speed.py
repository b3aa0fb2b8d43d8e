"""The speed suite's plumbing (the timings themselves are measured, not tested)."""

from __future__ import annotations

import numpy as np

from rapnet.bench.speed import _sgbm_roi, frame_pair, markdown, time_calls


def test_time_calls_interleaves_and_warms_up():
    calls = []
    res = time_calls({"a": lambda: calls.append("a"), "b": lambda: calls.append("b")}, repeat=2)
    assert calls == ["a", "b", "a", "b", "b", "a"]  # warm-up, then rotating order
    assert set(res) == {"a", "b"} and all(0 <= r["best_s"] <= r["median_s"] for r in res.values())


def test_frame_pair_falls_back_to_texture(tmp_path):
    left, right, label = frame_pair((64, 48), data=tmp_path)
    assert left.shape == right.shape == (48, 64, 3) and label == "random texture"
    assert np.array_equal(left[:, :-8], right[:, 8:])  # right = left shifted by 8 px


def test_sgbm_roi_crop_shape():
    left, right, _ = frame_pair((160, 120), data=None)
    out = _sgbm_roi(left, right, (60, 20, 40, 50), 16, 48)
    # rows 20 +- 2, columns from 60 - (48 - 1) - 2 = 11 to 60 + 40 + 2 = 102
    assert out.shape == (54, 91)


def test_markdown_has_every_row():
    t = {"best_s": 0.1, "median_s": 0.2}
    preset = {k: t for k in ("full onnx-wta", "full onnx-sgm", "full torch-wta", "roi onnx-wta",
                             "roi onnx-sgm", "roi onnx-sgm lean", "roi torch-wta", "onnx features",
                             "torch features", "corr numpy fused", "corr numpy blas", "corr in-graph")}
    preset.update(weights="random init", gflops_onnx=50.0, gflops_torch=20.0)
    doc = {"size": [640, 480], "scene": "s", "full_ndisp": 128, "box": [1, 2, 3, 4], "roi_range": [16, 80],
           "threads": 2, "repeat": 3, "cpu": "x", "load_avg": {"start": [1.0], "end": [2.0]},
           "matmul_gflops": 80.0, "presets": {"luo9n": preset},
           "classical": {k: t for k in ("full sad", "full sgbm", "roi sad", "roi sgbm")}}
    text = markdown(doc)
    assert "| luo9n (random init) | onnx-wta | 100 / 200 | 100 / 200 |" in text
    assert "OpenCV SGBM" in text and "80.0 GFLOP/s" in text and "inside the ONNX graph" in text
