"""The speed suite's plumbing (the timings themselves are measured, not tested)."""

from __future__ import annotations

import numpy as np

import json

import pytest

from rapnet.bench.speed import _sgbm_roi, frame_pair, markdown, scaled_setup, time_calls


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
                             "torch features", "corr numpy fused", "corr numpy blas", "corr in-graph",
                             "full onnx-roi", "roi onnx-roi", "roi onnx-roi lean")}
    preset["roi stages"] = {"features": t, "cost": {"best_s": 0.01, "median_s": 0.02}}
    preset.update(weights="random init", gflops_onnx=50.0, gflops_torch=20.0)
    doc = {"size": [640, 480], "scene": "s", "full_ndisp": 128, "box": [1, 2, 3, 4], "roi_range": [16, 80],
           "threads": 2, "repeat": 3, "cpu": "x", "load_avg": {"start": [1.0], "end": [2.0]},
           "matmul_gflops": 80.0, "presets": {"luo9n": preset},
           "classical": {k: t for k in ("full sad", "full sgbm", "roi sad", "roi sgbm")}}
    text = markdown(doc)
    assert "| luo9n (random init) | onnx-wta | 100 / 200 | 100 / 200 |" in text
    assert "OpenCV SGBM" in text and "80.0 GFLOP/s" in text and "inside the ONNX graph" in text
    assert "LR check in the box) | 100 / 200 | 100 / 200 |" in text
    assert "| luo9n (random init) | onnx-roi lean (4-path SGM + subpixel) | - | 100 / 200 |" in text
    assert "| luo9n | 100 / 200 | 10 / 20 | 110 |" in text  # stages and the sum of their bests
    assert "shipped presets" not in text   # a run without them
    preset.update({"full shipped": {"best_s": 0.3072, "median_s": 0.4}, "roi shipped": {"best_s": 0.05, "median_s": 0.06},
                   "shipped": ["luo-onnx-sgm", "luo-onnx-roi"]})
    text = markdown(doc)
    assert "| luo9n (random init) | luo-onnx-sgm | 307 / 400 | 1.00 | luo-onnx-roi | 50 / 60 |" in text


def test_scaled_setup_keeps_the_640x480_suite():
    assert scaled_setup((640, 480)) == {"box": (208, 52, 224, 376), "roi_range": (16, 80), "full_ndisp": 128}
    assert scaled_setup((160, 120)) == {"box": (52, 13, 56, 94), "roi_range": (4, 20), "full_ndisp": 32}


def test_bench_cli_runs_the_speed_suite(tmp_path):
    """``rapnet bench --suite speed`` is the speed suite: one real run on a small frame."""
    pytest.importorskip("torch")
    from rapnet.cli import main

    out = tmp_path / "speed.json"
    assert main(["bench", "--suite", "speed", "--json", str(out), "--speed-size", "96x72",
                 "--method", "luo9n", "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert doc["size"] == [96, 72] and doc["box"] == list(scaled_setup((96, 72))["box"])
    r = doc["presets"]["luo9n"]
    assert r["shipped"] == ["luo-onnx-sgm", "luo-onnx-roi"]
    for key in ("roi onnx-roi", "roi onnx-roi lean", "full onnx-roi", "roi onnx-sgm", "full sgbm", "full shipped",
                "roi shipped"):
        t = r[key] if key in r else doc["classical"][key]
        assert 0 < t["best_s"] <= t["median_s"]
    assert set(r["roi stages"]) == {"features", "cost", "optimise + refine"}
    assert "onnx-roi" in (tmp_path / "speed.md").read_text()


def test_bench_cli_speed_suite_runs_alone(tmp_path):
    from rapnet.cli import main

    # the CLI turns the ConfigError into exit status 2 with a message
    assert main(["bench", "--suite", "speed", "--suite", "robustness", "--json", str(tmp_path / "a.json")]) == 2
    assert main(["bench", "--suite", "robustness", "--json", str(tmp_path / "a.json")]) == 2  # no --method


def test_roi_stages_cut_the_region_match_roi_cuts(tmp_path):
    """The stages run on match_roi's own region (a box narrower than the range is widened)
    and their last one gives match_roi's disparities inside the box."""
    pytest.importorskip("torch")
    import rapnet_tests_onnx_nets  # registered by tests/conftest.py

    from rapnet.bench.speed import roi_stage_calls
    from rapnet.roi import match_roi
    from rapnet.stereo import StereoMatcher

    model = rapnet_tests_onnx_nets.export_model(tmp_path / "m.onnx")[1]
    base = np.random.default_rng(1).integers(0, 256, (60, 140, 3), dtype=np.uint8)
    left, right = np.ascontiguousarray(base[:, 10:130]), np.ascontiguousarray(base[:, 16:136])
    m = StereoMatcher.from_preset("luo-onnx-roi", cost={"model": str(model)})
    for box, (a, b) in (((5, 30, 10, 10), (0, 30)), ((40, 10, 30, 20), (2, 14))):
        r = match_roi(m, left, right, box, a, b)
        calls = roi_stage_calls(m, left, right, box, a, b)
        calls["features"]()
        cv = calls["cost"]()
        lx, ly, lw, lh = r.left_window
        assert cv.shape == (lh, lw, b - a), box
        got = calls["optimise + refine"]().data
        x, y, w, h = box
        np.testing.assert_array_equal(got[y - ly:y - ly + h, x - lx:x - lx + w], r.disparity.data[y:y + h, x:x + w])
