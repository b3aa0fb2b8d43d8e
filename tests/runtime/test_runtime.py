"""The torch-free runtime: parity with the torch cost, correlation values, bad model files."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from rapnet.errors import ModelError, ShapeError, ValueRangeError
from rapnet.runtime.correlation import correlation_cost
from rapnet.runtime.cost import OnnxLuoCost, default_model
from rapnet.runtime.session import FeatureModel, normalize_image

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("shape,d_min,d_max", [((19, 31), 0, 9), ((40, 64), 3, 20), ((33, 90), 0, 64)])
@pytest.mark.parametrize("output", ["neg_log_softmax", "neg_score", "one_minus_prob"])
def test_cost_equals_torch(net_and_model, shape, d_min, d_max, output):
    from rapnet.nets.cost import LuoCost

    net, path = net_and_model
    rng = np.random.default_rng(shape[1] + d_min)
    left = rng.integers(0, 256, shape, dtype=np.uint8)
    right = np.roll(left, -4, axis=1)
    ref = LuoCost(net, output, scale=2.0)(left, right, d_min, d_max).cost
    got = OnnxLuoCost(path, output=output, scale=2.0, block=16, threads=1)(left, right, d_min, d_max)
    assert got.shape == ref.shape and got.d_min == d_min
    inf = np.isinf(ref)
    assert np.array_equal(np.isinf(got.cost), inf)
    assert np.abs(got.cost[~inf] - ref[~inf]).max() < 1e-4


def test_normalize_matches_torch():
    from rapnet.nets.luo import prepare_image

    img = np.random.default_rng(0).integers(0, 256, (7, 9, 3), dtype=np.uint8)
    for c in (1, 3):
        assert np.allclose(normalize_image(img, c), prepare_image(img, c).numpy(), atol=1e-6)


def test_correlation_hand_values():
    # C=1, one row: left [1, 2, 3], right [4, 5, 6]; score(x, d) = l[x] * r[x - d]
    fl = np.array([[[1.0, 2.0, 3.0]]], np.float32)
    fr = np.array([[[4.0, 5.0, 6.0]]], np.float32)
    c = correlation_cost(fl, fr, 0, 3, output="neg_score")[0]
    inf = np.inf
    assert np.array_equal(c, np.array([[-4, inf, inf], [-10, -8, inf], [-18, -15, -12]], np.float32))
    # -log softmax over the valid disparities of x = 2: scores 18, 15, 12
    s = np.array([18.0, 15.0, 12.0])
    want = np.log(np.exp(s).sum()) - s
    got = correlation_cost(fl, fr, 0, 3)[0, 2]
    assert np.allclose(got, want, atol=1e-5)
    assert correlation_cost(fl, fr, 0, 3)[0, 0, 0] == 0.0  # one valid disparity: p = 1


def test_correlation_offset_right_map_equals_full():
    rng = np.random.default_rng(3)
    fl = rng.standard_normal((4, 5, 50)).astype(np.float32)
    fr = rng.standard_normal((4, 5, 50)).astype(np.float32)
    full = correlation_cost(fl, fr, 2, 12, block=8)
    # left columns 20..35 against right columns 8..33 only, in left-window coordinates
    part = correlation_cost(fl[:, :, 20:36], fr[:, :, 8:34], 2, 12, block=8, right_x0=8 - 20,
                            right_limits=(-20, 30))
    assert np.allclose(part, full[:, 20:36], atol=1e-5)
    assert np.array_equal(np.isinf(part), np.isinf(full[:, 20:36]))


def test_region_volume_equals_full_frame(net_and_model):
    _, path = net_and_model
    rng = np.random.default_rng(5)
    left = rng.integers(0, 256, (40, 70), dtype=np.uint8)
    right = np.roll(left, -3, axis=1)
    cost = OnnxLuoCost(path, block=16)
    full = cost(left, right, 1, 17).cost
    for x, y, w, h in ((0, 0, 20, 12), (30, 10, 25, 20), (50, 28, 20, 12)):
        reg = cost.region_volume(left, right, (x, y, w, h), (max(0, x - 16), min(70, x + w - 1)), 1, 17).cost
        want = full[y:y + h, x:x + w]
        assert np.array_equal(np.isinf(reg), np.isinf(want))
        assert np.abs(reg[np.isfinite(reg)] - want[np.isfinite(want)]).max() < 1e-5


def test_census_part_adds_the_census_bits(net_and_model):
    """learned + census = the learned volume plus weight x the census cost's volume, +inf kept."""
    from rapnet.cost import census

    _, path = net_and_model
    rng = np.random.default_rng(7)
    left = rng.integers(0, 256, (30, 60), dtype=np.uint8)
    right = np.roll(left, -5, axis=1)
    learned = OnnxLuoCost(path, block=16, scale=0.5)(left, right, 2, 20).cost
    both = OnnxLuoCost(path, block=16, scale=0.5, census=7, census_weight=0.25)(left, right, 2, 20).cost
    bits = census(left.astype(np.float32), right.astype(np.float32), 2, 20, window=7).cost
    assert np.array_equal(np.isinf(both), np.isinf(learned))
    fin = np.isfinite(learned)
    assert np.abs(both[fin] - (learned[fin] + 0.25 * bits[fin])).max() < 1e-4
    assert OnnxLuoCost(path, census=7, census_weight=0.25).census_cap == 0.25 * 48
    # and the winners move towards census's: the 5-pixel shift wins almost everywhere
    assert (np.argmin(both[:, 25:], axis=2) + 2 == 5).mean() > 0.9


def test_census_region_volume_equals_full_frame(net_and_model):
    _, path = net_and_model
    rng = np.random.default_rng(8)
    left = rng.integers(0, 256, (40, 70), dtype=np.uint8)
    right = np.roll(left, -3, axis=1)
    cost = OnnxLuoCost(path, block=16, census=5, census_weight=0.5)
    full = cost(left, right, 1, 17).cost
    for x, y, w, h in ((0, 0, 20, 12), (30, 10, 25, 20), (50, 28, 20, 12)):
        rm = np.empty(h, np.float32)
        reg = cost.region_volume(left, right, (x, y, w, h), (max(0, x - 16), min(70, x + w - 1)), 1, 17,
                                 row_max=rm).cost
        want = full[y:y + h, x:x + w]
        assert np.array_equal(np.isinf(reg), np.isinf(want))
        assert np.abs(reg[np.isfinite(reg)] - want[np.isfinite(want)]).max() < 1e-4
        assert (rm >= np.where(np.isfinite(reg), reg, -np.inf).max(axis=(1, 2))).all()  # still a bound


def test_bad_arguments(net_and_model):
    _, path = net_and_model
    img = np.zeros((12, 20), np.uint8)
    with pytest.raises(ValueRangeError, match="d_min < d_max"):
        OnnxLuoCost(path)(img, img, 5, 5)
    with pytest.raises(ValueRangeError, match="unknown cost output"):
        OnnxLuoCost(path, output="prob")
    with pytest.raises(ValueRangeError, match="scale"):
        OnnxLuoCost(path, scale=0.0)
    with pytest.raises(ValueRangeError, match="census window"):
        OnnxLuoCost(path, census=4)
    with pytest.raises(ValueRangeError, match="census_weight"):
        OnnxLuoCost(path, census=7, census_weight=-1)


def test_metadata(net_and_model):
    _, path = net_and_model
    m = FeatureModel(path, threads=1)
    assert (m.name, m.receptive_field, m.channels, m.in_channels) == ("luo9n", 9, 32, 1)
    assert m.info == {"steps": 0, "note": "test"}


def test_truncated_model_is_model_error(net_and_model, tmp_path):
    _, path = net_and_model
    data = path.read_bytes()
    bad = tmp_path / "cut.onnx"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelError, match="truncated or corrupt"):
        FeatureModel(bad)
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x00not a model" * 10)
    with pytest.raises(ModelError):
        OnnxLuoCost(junk)
    with pytest.raises(ModelError, match="not found"):
        FeatureModel(tmp_path / "missing.onnx")


def test_foreign_onnx_is_model_error(tmp_path):
    import onnx
    from onnx import TensorProto, helper

    g = helper.make_graph([helper.make_node("Identity", ["x"], ["y"])], "g",
                          [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1])],
                          [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1])])
    p = tmp_path / "other.onnx"
    onnx.save(helper.make_model(g), str(p))
    with pytest.raises(ModelError, match="not a rapnet feature model"):
        FeatureModel(p)


def test_default_model_missing_says_how(monkeypatch, tmp_path):
    import rapnet.runtime.cost as rc

    monkeypatch.setattr(rc, "WEIGHTS_DIR", tmp_path)
    with pytest.raises(ModelError, match="train them"):
        default_model("luo9n")
    (tmp_path / "luo9n.safetensors").write_bytes(b"x")
    with pytest.raises(ModelError, match="export_onnx.py --checkpoint"):
        default_model("luo9n")
    (tmp_path / "luo9n.onnx").write_bytes(b"x")
    assert default_model("luo9n") == tmp_path / "luo9n.onnx"


def test_no_torch_import(net_and_model):
    """The whole inference path runs with torch made unimportable."""
    _, path = net_and_model
    code = textwrap.dedent(f"""
        import sys
        sys.modules["torch"] = None          # `import torch` now raises ImportError
        try:
            import torch
        except ImportError:
            pass
        else:
            raise SystemExit("torch importable")
        import numpy as np
        import rapnet.runtime
        from rapnet.runtime import OnnxLuoCost
        from rapnet.stereo import StereoMatcher
        img = np.random.default_rng(0).integers(0, 256, (24, 40), dtype=np.uint8)
        cv = OnnxLuoCost({str(path)!r}, threads=1)(img, np.roll(img, -2, axis=1), 0, 8)
        assert cv.shape == (24, 40, 8) and np.isinf(cv.cost[:, 0, 1:]).all()
        m = StereoMatcher.from_preset("luo-onnx-wta", cost={{"model": {str(path)!r}}})
        d = m.compute(img, np.roll(img, -2, axis=1), 0, 8)
        assert d.shape == (24, 40)
        print("ok")
    """)
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().endswith("ok")


@pytest.mark.parametrize("output", ["neg_log_softmax", "neg_score", "one_minus_prob"])
def test_blas_and_fused_correlation_agree(output):
    rng = np.random.default_rng(11)
    fl = rng.standard_normal((8, 6, 70)).astype(np.float32)
    fr = rng.standard_normal((8, 6, 70)).astype(np.float32)
    a = correlation_cost(fl, fr, 3, 40, output, 1.5, method="fused")
    b = correlation_cost(fl, fr, 3, 40, output, 1.5, block=16, method="blas")
    assert np.array_equal(np.isinf(a), np.isinf(b))
    assert np.abs(a[np.isfinite(a)] - b[np.isfinite(b)]).max() < 1e-4
    with pytest.raises(ValueRangeError, match="unknown correlation method"):
        correlation_cost(fl, fr, 0, 4, method="loop")


@pytest.mark.parametrize("aggregate", [3, 5])
def test_aggregated_cost_equals_torch(net_and_model, aggregate):
    from rapnet.nets.cost import LuoCost

    net, path = net_and_model
    rng = np.random.default_rng(aggregate)
    left = rng.integers(0, 256, (26, 48), dtype=np.uint8)
    right = np.roll(left, -3, axis=1)
    ref = LuoCost(net, scale=0.5, aggregate=aggregate)(left, right, 1, 13).cost
    got = OnnxLuoCost(path, scale=0.5, aggregate=aggregate)(left, right, 1, 13).cost
    inf = np.isinf(ref)
    assert np.array_equal(np.isinf(got), inf)
    assert np.abs(got[~inf] - ref[~inf]).max() < 1e-4
    with pytest.raises(ValueRangeError, match="odd"):
        OnnxLuoCost(path, aggregate=4)


@pytest.mark.parametrize("k", [3, 5])
def test_box_aggregate_equals_torch_for_any_inf_pattern(k):
    torch = pytest.importorskip("torch")
    from rapnet.nets.cost import box_aggregate as torch_box
    from rapnet.runtime.cost import box_aggregate

    rng = np.random.default_rng(k)
    c = rng.random((12, 20, 6)).astype(np.float32)
    x, d = np.arange(20)[:, None], np.arange(4, 10)[None]
    c[:, x - d < 0] = np.inf                      # the column rule (separable counts)
    scattered = c.copy()
    scattered[5, 7, 3] = scattered[0, 19, 0] = np.inf  # any other pattern (counted)
    for vol in (c, scattered):
        got = box_aggregate(vol, k)
        ref = torch_box(torch.from_numpy(vol.copy()), k).numpy()
        assert np.array_equal(np.isinf(got), np.isinf(ref))
        assert np.abs(got[np.isfinite(got)] - ref[np.isfinite(ref)]).max() < 1e-5


def test_opening_a_model_sets_passive_openmp_wait_unless_given(net_and_model):
    """Importing rapnet.runtime changes nothing; the first feature model's session tunes the process."""
    code = textwrap.dedent(f"""
        import os, rapnet.runtime as rt
        before = os.environ.get('OMP_WAIT_POLICY'), rt.MALLOC_TUNED
        rt.FeatureModel({str(net_and_model[1])!r}, threads=1)
        print(before, os.environ.get('OMP_WAIT_POLICY'), rt.MALLOC_TUNED is not None)
    """)
    env = {k: v for k, v in __import__("os").environ.items() if k != "OMP_WAIT_POLICY"}
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
    assert r.stdout.strip() == "(None, None) PASSIVE True", r.stderr[-500:]
    env["OMP_WAIT_POLICY"] = "ACTIVE"
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
    assert r.stdout.strip() == "('ACTIVE', None) ACTIVE True", r.stderr[-500:]


def test_run_valid_is_the_padded_run_cropped(net_and_model, monkeypatch):
    from rapnet.runtime import session

    _, path = net_and_model
    m = FeatureModel(path, threads=1)
    k = m.half
    x = np.random.default_rng(3).standard_normal((1, m.in_channels, 21 + 2 * k, 30 + 2 * k)).astype(np.float32)
    want = m.run(x)[:, :, k:-k, k:-k]
    got = m.run_valid(x)
    assert got.shape == (1, m.channels, 21, 30) and np.array_equal(got, want)
    monkeypatch.setattr(session, "_unpadded_session", lambda *a: None)  # a graph without the input Pad
    plain = FeatureModel(path, threads=1)
    assert np.array_equal(plain.run_valid(x), want)
    with pytest.raises(ShapeError, match="H >"):
        m.run_valid(x[:, :, :2 * k])


@pytest.mark.parametrize("output", ["neg_log_softmax", "neg_score", "one_minus_prob"])
@pytest.mark.parametrize("k", [3, 5])
def test_fused_aggregation_equals_box_aggregate(output, k):
    from rapnet.runtime.cost import box_aggregate

    rng = np.random.default_rng(k)
    fl = rng.standard_normal((6, 13, 40)).astype(np.float32)
    fr = rng.standard_normal((6, 13, 52)).astype(np.float32)
    for kw in ({}, {"right_x0": -12, "right_limits": (-5, 40)}):  # a full frame; a region near the left border
        ref = box_aggregate(correlation_cost(fl, fr, 2, 14, output, **kw), k, 0.5)
        got = correlation_cost(fl, fr, 2, 14, output, 0.5, aggregate=k, **kw)
        assert np.array_equal(np.isinf(got), np.isinf(ref)) and not np.isnan(got).any()
        assert np.abs(got[np.isfinite(got)] - ref[np.isfinite(ref)]).max() < 1e-5
    with pytest.raises(ValueRangeError, match="odd"):
        correlation_cost(fl, fr, 0, 4, aggregate=2)
    with pytest.raises(ValueRangeError, match="fused method only"):
        correlation_cost(fl, fr, 0, 4, aggregate=3, method="blas")


def test_tuning_keeps_freed_arrays_for_reuse():
    """With the malloc tuning (applied when a feature model opens), arrays of 10-25 MB freed and made again (in several threads, as
    the ROI path's kernels do) come back without fresh pages."""
    code = textwrap.dedent("""
        import resource, threading, numpy as np, rapnet.runtime as rt
        rt.tune_process()
        def work():
            a = np.ones(5 << 20, np.float32); b = np.ones(3 << 20, np.float32); del a
            c = np.ones(6 << 20, np.float32)
        work()
        r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(5):
            t = threading.Thread(target=work); t.start(); t.join()
            work()
        print(rt.MALLOC_TUNED, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0)
    """)
    env = {k: v for k, v in __import__("os").environ.items() if k != "RAPNET_MALLOC_TUNING"}
    runs = {}
    for flag in ("1", "0"):
        env["RAPNET_MALLOC_TUNING"] = flag
        r = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr[-500:]
        tuned, faults = r.stdout.split()
        runs[flag] = (tuned, int(faults))
    assert runs["0"][0] == "False"
    if runs["1"][0] == "True":  # glibc
        assert runs["1"][1] * 3 < runs["0"][1], runs


@pytest.mark.parametrize("aggregate", [1, 3])
def test_row_max_and_finite_ranges_describe_the_volume(aggregate):
    from rapnet.optim._sgm_kernels import finite_max
    from rapnet.runtime.correlation import finite_ranges

    rng = np.random.default_rng(aggregate)
    fl = rng.standard_normal((5, 9, 30)).astype(np.float32)
    fr = rng.standard_normal((5, 9, 41)).astype(np.float32)
    for kw in ({}, {"right_x0": -11, "right_limits": (-4, 30)}):
        rm = np.empty(9, np.float32)
        c = correlation_cost(fl, fr, 2, 14, scale=0.5, aggregate=aggregate, row_max=rm, **kw)
        assert np.array_equal(rm, [finite_max(c[y:y + 1]) for y in range(9)])
        lo, hi = finite_ranges(30, 2, 14, kw.get("right_x0", 0), 41, kw.get("right_limits"))
        i = np.arange(12)[None]
        assert np.array_equal(np.isfinite(c), np.broadcast_to((i >= lo[:, None]) & (i < hi[:, None]), c.shape))
    with pytest.raises(ValueRangeError, match="row_max"):
        correlation_cost(fl, fr, 0, 4, row_max=np.empty(3, np.float32))


def test_local_norm_model_exports_and_matches_torch(tmp_path):
    """A tower with a local input normalisation (receptive field 15) exports as one graph:
    onnxruntime gives torch's costs, and its region volumes the full frame's."""
    import torch

    from rapnet.nets.cost import LuoCost
    from rapnet.nets.luo import LuoNet, get_preset
    from rapnet.nets.onnx_export import export_onnx

    torch.manual_seed(0)
    net = LuoNet(get_preset("luo9s", local_norm=7)).eval()
    export_onnx(net, tmp_path / "ln.onnx", info={"steps": 0})
    rng = np.random.default_rng(2)
    left = rng.integers(0, 256, (40, 64), dtype=np.uint8)
    right = np.roll(left, -3, axis=1)
    ref = LuoCost(net, "neg_log_softmax")(left, right, 0, 16).cost
    cost = OnnxLuoCost(tmp_path / "ln.onnx", block=16)
    assert cost.half == 7
    got = cost(left, right, 0, 16).cost
    fin = np.isfinite(ref)
    assert np.array_equal(np.isfinite(got), fin) and np.abs(got[fin] - ref[fin]).max() < 1e-4
    reg = cost.region_volume(left, right, (20, 5, 20, 20), (4, 40), 0, 16).cost
    want = got[5:25, 20:40]
    assert np.array_equal(np.isinf(reg), np.isinf(want))
    assert np.abs(reg[np.isfinite(reg)] - want[np.isfinite(want)]).max() < 1e-5
