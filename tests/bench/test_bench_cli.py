import json

import numpy as np
import pytest

from rapnet.bench import core, peers
from rapnet.bench.suites import robustness_suite
from rapnet.cli import main
from rapnet.errors import ConfigError
from rapnet.io import StereoSample, write_disparity, write_image
from rapnet.types import Disparity

ROW_METRICS = ["density", "bad_0.5", "bad_1", "bad_2", "bad_4", "epe", "rmse", "d1", "mse", "ssim"]


def _write_scene(folder, rng, d=4, h=40, w=64, nonocc=False):
    import cv2

    base = cv2.GaussianBlur(rng.uniform(0, 255, (h, w + d)).astype(np.float32), (0, 0), 0.8)
    base = np.clip(base * 3 - 255, 0, 255).astype(np.uint8)
    write_image(folder / "left.png", np.ascontiguousarray(base[:, :w]))
    write_image(folder / "right.png", np.ascontiguousarray(base[:, d:]))
    gt = np.full((h, w), float(d), np.float32)
    gt[0, :] = np.inf  # unknown
    write_disparity(folder / "gt.pfm", gt)
    if nonocc:
        mask = np.full((h, w), 255, np.uint8)
        mask[:, :d] = 0
        write_image(folder / "nonocc.png", mask)
    (folder / "meta.json").write_text(json.dumps({"ndisp": 16}))


@pytest.fixture
def tiny_dataset(tmp_path, rng):
    root = tmp_path / "tinyset"
    _write_scene(root / "a", rng, nonocc=True)
    _write_scene(root / "b", rng, d=6)
    return root


@pytest.fixture
def fake_method():
    """A method that answers the true constant shift of the tiny scenes minus 1 px."""
    calls = []

    def factory():
        def run(left, right, ndisp):
            calls.append((left.shape[0], ndisp))
            out = np.full(left.shape[:2], 3.0, np.float32)
            out[:, :2] = np.nan
            return Disparity(out)
        return run

    peers.register_method("test-fake", factory, replace=True)
    yield calls
    peers._REGISTRY.pop("test-fake", None)


def test_bench_json_schema_table_and_plot(tmp_path, tiny_dataset, fake_method):
    out = tmp_path / "out" / "bench.json"
    plot = tmp_path / "out" / "bench.png"
    rc = main(["bench", "--data", str(tiny_dataset), "--data", str(tiny_dataset / "a"),
               "--method", "opencv-bm,test-fake", "--json", str(out), "--plot", str(plot), "--quiet"])
    assert rc == 0
    doc = json.loads(out.read_text())
    assert set(doc) == {"results", "summary", "machine"}
    rows = doc["results"]
    assert [(r["dataset"], r["scene"], r["method"]) for r in rows] == [
        ("tinyset", "a", "opencv-bm"), ("tinyset", "a", "test-fake"),
        ("tinyset", "b", "opencv-bm"), ("tinyset", "b", "test-fake"),
        ("tinyset", "a", "opencv-bm"), ("tinyset", "a", "test-fake"),
    ]
    for r in rows:
        for k in ["width", "height", "ndisp", "time_s", *ROW_METRICS]:
            assert k in r, k
        assert (r["width"], r["height"], r["ndisp"]) == (64, 40, 16)
        assert r["time_s"] > 0
        assert ("bad_2_nonocc" in r) == (r["scene"] == "a")
    fake_a = rows[1]
    # scene a: shift 4, answer 3 (off by 1), columns 0-1 missing; row 0 of gt unknown
    assert fake_a["bad_0.5"] == pytest.approx(100.0)
    assert fake_a["bad_2"] == pytest.approx(100 * 2 / 64)
    assert fake_a["density"] == pytest.approx(100 * 62 / 64)
    assert fake_a["epe"] == pytest.approx(1.0)
    assert fake_a["bad_2_nonocc"] == pytest.approx(0.0)  # nonocc excludes columns 0-3
    assert fake_method == [(40, 16), (40, 16), (40, 16), (40, 16)]  # untimed warm-up strip first
    summary = {s["method"]: s for s in doc["summary"]}
    assert set(summary) == {"opencv-bm", "test-fake"}
    s = summary["test-fake"]
    assert s["dataset"] == "tinyset" and s["n_scenes"] == 3
    b_row = rows[3]
    assert s["bad_1"] == pytest.approx((2 * fake_a["bad_1"] + b_row["bad_1"]) / 3)
    total_t = sum(r["time_s"] for r in rows if r["method"] == "test-fake")
    assert s["s_per_mpix"] == pytest.approx(total_t / (3 * 64 * 40 / 1e6))
    assert s["bad_2_nonocc"] == pytest.approx(0.0)
    m = doc["machine"]
    for k in ["cpu", "cores", "python", "numpy", "opencv", "torch", "load_avg_start",
              "load_avg_end", "date"]:
        assert k in m
    md = out.with_suffix(".md").read_text()
    assert "| tinyset | test-fake | 3 |" in md and "bad-2 %" in md
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]  # no temp files left


def test_unknown_method_fails_before_any_work(tmp_path, tiny_dataset, capsys):
    out = tmp_path / "x.json"
    rc = main(["bench", "--data", str(tiny_dataset), "--method", "opencv-bm,nonsense",
               "--json", str(out), "--quiet"])
    assert rc == 2 and not out.exists()
    assert "unknown method 'nonsense'" in capsys.readouterr().err


def test_nothing_to_bench(tmp_path):
    assert main(["bench", "--method", "opencv-bm", "--json", str(tmp_path / "x.json")]) == 2


def test_missing_folder(tmp_path, capsys):
    rc = main(["bench", "--data", str(tmp_path / "none"), "--method", "opencv-bm",
               "--json", str(tmp_path / "x.json"), "--quiet"])
    assert rc == 2 and "not found" in capsys.readouterr().err


def test_methods_interleave_and_rotate():
    order = []

    def make(name):
        def run(left, right, ndisp):
            order.append(name)
            return Disparity(np.zeros(left.shape[:2], np.float32))
        return run

    img = np.zeros((4, 6), np.uint8)
    samples = [StereoSample(img, img, None, None, 8, f"s{i}", "d") for i in range(3)]
    rows = core.run_bench(samples, {"x": make("x"), "y": make("y")}, progress=False, warmup=False)
    assert order == ["x", "y", "y", "x", "x", "y"]
    assert [(r["scene"], r["method"]) for r in rows] == [
        ("s0", "x"), ("s0", "y"), ("s1", "x"), ("s1", "y"), ("s2", "x"), ("s2", "y")]


def test_wrong_output_shape_is_named():
    img = np.zeros((4, 6), np.uint8)
    sample = StereoSample(img, img, None, None, 8, "s", "d")
    bad = {"m": lambda left, right, ndisp: Disparity(np.zeros((3, 3), np.float32))}
    with pytest.raises(Exception, match=r"method 'm' returned a \(3, 3\) disparity"):
        core.run_bench([sample], bad, progress=False)


def test_suite_runs_through_the_bench(tmp_path, monkeypatch):
    small = robustness_suite(seed=1, width=96, height=64, ndisp=16)
    monkeypatch.setattr("rapnet.bench.suites.SUITES", {"robustness": lambda seed: small})
    out = tmp_path / "rob.json"
    assert main(["bench", "--suite", "robustness", "--method", "opencv-sgbm",
                 "--json", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert [r["scene"] for r in doc["results"]] == [s.name for s in small]
    assert all("bad_2_nonocc" in r for r in doc["results"])
    assert doc["summary"][0]["dataset"] == "robustness"


def test_localisation_scenes_choice_is_checked(tmp_path):
    from rapnet.bench import localisation

    with pytest.raises(ConfigError, match="--scenes"):
        localisation.main(["census-sgm"], 1, 2611, str(tmp_path / "o.json"), quiet=True, scenes="kitchen")
