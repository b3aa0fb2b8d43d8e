"""StereoMatcher: presets, config validation before any work, bad input, a known shift."""

from __future__ import annotations

import numpy as np
import pytest

from rapnet.errors import ConfigError, ShapeError, ValueRangeError
from rapnet.stereo import StereoConfig, StereoMatcher, list_presets, load_config


def _pair(d_true=4, shape=(30, 70), seed=0):
    rng = np.random.default_rng(seed)
    wide = rng.integers(0, 256, (shape[0], shape[1] + d_true), dtype=np.uint8)
    return wide[:, :shape[1]], wide[:, d_true:d_true + shape[1]]


def test_required_presets_exist():
    assert {"sad", "ssd", "zsad", "lssad", "ncc", "census-wta", "census-sgm", "graphcut"} <= set(list_presets())


@pytest.mark.parametrize("name", ["sad", "ssd", "zsad", "lssad", "ncc", "census-wta", "census-sgm", "census-sgm4",
                                  "census-sgm3", "graphcut"])
def test_every_preset_recovers_a_known_shift(name):
    left, right = _pair()
    m = StereoMatcher.from_preset(name)
    d = m.compute(left, right, 0, 10)
    assert d.shape == left.shape
    inner = d.data[5:-5, 14:-6]
    assert np.nanmean(np.abs(inner - 4) < 0.5) > 0.97
    assert set(m.timings) == {"cost", "optimise", "refine", "total"}


def test_cost_volume_and_default_range():
    left, right = _pair()
    m = StereoMatcher.from_preset("sad", ndisp=12)
    cv = m.cost_volume(left, right)
    assert cv.shape == (30, 70, 12) and cv.d_min == 0
    assert m.compute(left, right, d_min=2).shape == left.shape


def test_colour_input_and_colour_matching():
    rng = np.random.default_rng(2)
    wide = rng.integers(0, 256, (20, 54, 3), dtype=np.uint8)
    left, right = wide[:, :50], wide[:, 4:54]
    for colour in (False, True):
        d = StereoMatcher.from_preset("sad", color=colour).compute(left, right, 0, 8)
        assert (d.data[3:-3, 10:-5] == 4).all()


def test_overrides_merge_into_sections():
    cfg = load_config("census-sgm", optimise={"p2": 64}, cost={"window": [7, 9]})
    assert cfg.optimise.p2 == 64 and cfg.optimise.paths == 8
    assert cfg.cost.params["window"] == (7, 9)
    cfg = load_config("census-sgm", optimise={"name": "wta"})
    assert cfg.optimise.name == "wta"


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(ConfigError, match="unknown stereo preset 'nope'; known presets: .*census-sgm"):
        StereoMatcher.from_preset("nope")


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"cost": {"windw": 5}}, "unknown parameter\\(s\\) windw"),
        ({"cost": {"window": 4}}, "odd"),
        ({"cost": {"name": "nope"}}, "unknown cost 'nope'"),
        ({"optimise": {"p1": -1}}, "sgm p1 must be a number >= 0"),
        ({"optimise": {"p1": 40, "p2": 10}}, "p2 >= p1"),
        ({"optimise": {"paths": 6}}, "sgm paths must be one of 3, 4, 8"),
        ({"optimise": {"paths": 3}, "refine": [{"name": "uniqueness"}]}, "paths: 3 exists only on the fused census"),
        ({"optimise": {"paths": 3}, "cost": {"aggregate": 3}}, "paths: 3 exists only on the fused census"),
        ({"optimise": {"threads": 3}}, "sgm threads must be an integer in \\[1, 2\\]"),
        ({"optimise": {"name": "bp"}}, "optimise: name must be one of wta, sgm, graphcut"),
        ({"optimise": {"pp": 1}}, "unknown key\\(s\\) pp"),
        ({"refine": [{"name": "median", "size": 4}]}, "median size must be one of 1, 3, 5"),
        ({"refine": [{"name": "blur"}]}, "unknown refinement step 'blur'"),
        ({"refine": [{"name": "subpixel", "method": "cubic"}]}, "subpixel method"),
        ({"ndisp": 0}, "ndisp must be an integer >= 1"),
        ({"colour": True}, "unknown key\\(s\\) colour"),
    ],
)
def test_bad_config_values(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_config("census-sgm", **overrides)


def test_impossible_orders_fail_at_config_time():
    with pytest.raises(ConfigError, match="'lr_check' reads the cost volume, so it must come before 'median'"):
        load_config("sad", refine=["median", "lr_check"])
    with pytest.raises(ConfigError, match="graphcut leaves no winners"):
        load_config("graphcut", refine=["subpixel"])
    with pytest.raises(ConfigError, match="appears 2 times"):
        load_config("sad", refine=["median", "median"])
    with pytest.raises(ConfigError, match="'cost' is required"):
        StereoConfig.from_dict({"optimise": "wta"})


def test_yaml_file_path(tmp_path):
    p = tmp_path / "mine.yaml"
    p.write_text("cost: {name: zsad, window: 3}\nrefine: [subpixel]\n")
    m = StereoMatcher.from_preset(p)
    assert m.config.name == "mine" and m.config.cost.name == "zsad"
    p.write_text("cost: [1, 2\n")
    with pytest.raises(Exception, match="not valid YAML"):
        StereoMatcher.from_preset(p)


def test_bad_input_raises_named_errors():
    left, right = _pair()
    m = StereoMatcher.from_preset("sad")
    with pytest.raises(ShapeError, match="same size"):
        m.compute(left, right[:, :-1], 0, 8)
    with pytest.raises(ValueRangeError, match="does not fit an image 70 pixels wide"):
        m.compute(left, right, 0, 80)
    with pytest.raises(ValueRangeError, match="does not fit"):
        StereoMatcher.from_preset("sad", ndisp=100).compute(left, right)
    bad = left.astype(np.float32)
    bad[3, 3] = np.nan
    with pytest.raises(ValueRangeError, match="NaN"):
        m.compute(bad, right.astype(np.float32), 0, 8)


@pytest.mark.slow
def test_real_pair_end_to_end(shared_stereo):
    from rapnet.io import read_scene
    from rapnet.metrics import bad_pixel_rate

    s = read_scene(shared_stereo / "middlebury2001" / "tsukuba")
    d = StereoMatcher.from_preset("census-sgm").compute(s.left, s.right, 0, s.ndisp).data
    assert bad_pixel_rate(d, s.gt, 2.0) < 8.0  # measured 3.7 % (SGBM 3-way about 10 % on this dataset)


@pytest.mark.slow
def test_bundled_bin_scene_end_to_end():
    from rapnet.cli.disparity import BUNDLED_PAIR
    from rapnet.io import read_scene
    from rapnet.metrics import bad_pixel_rate

    s = read_scene(BUNDLED_PAIR)
    d = StereoMatcher.from_preset("census-sgm").compute(s.left, s.right, 0, s.ndisp).data
    assert bad_pixel_rate(d, s.gt, 2.0) < 15.0  # measured 7.1 %


@pytest.mark.parametrize("overrides", [{}, {"optimise": {"paths": 4}}, {"color": True},
                                       {"optimise": {"p2_gamma": 20.0}}])
def test_fused_census_sgm_agrees_with_the_general_chain(overrides):
    rng = np.random.default_rng(4)
    base = rng.integers(0, 256, (40, 90, 3), dtype=np.uint8)
    left, right = base[:, :80], base[:, 6:86]
    noisy = np.clip(right.astype(int) + rng.integers(-20, 21, right.shape), 0, 255).astype(np.uint8)
    cfg = load_config("census-sgm", **overrides)
    fast = StereoMatcher(cfg).compute(left, noisy, 0, 16).data
    slow = StereoMatcher(cfg, fast=False).compute(left, noisy, 0, 16).data
    same = (np.isnan(fast) & np.isnan(slow)) | (np.abs(fast - slow) < 1e-3)
    # they differ only in what an out-of-image sample costs (possible vs observed maximum)
    assert same[:, 16:].mean() > 0.99
    assert np.nanmean(np.abs(fast[:, 16:] - 6) < 1) > 0.95


@pytest.mark.parametrize("overrides", [{}, {"optimise": {"paths": 4}}, {"optimise": {"p2_gamma": 20.0}}])
def test_full_frame_fused_sgm_agrees_with_the_volume_chain(overrides):
    """A non-census SGM chain on a whole frame takes the fused SGM + winners pass (the region
    that starts at column 0): the same map as the float volume chain, subpixel within 1e-4 px."""
    rng = np.random.default_rng(5)
    base = rng.integers(0, 256, (40, 90), dtype=np.uint8)
    left, right = base[:, :80], base[:, 6:86]
    noisy = np.clip(right.astype(int) + rng.integers(-20, 21, right.shape), 0, 255).astype(np.uint8)
    cfg = load_config("census-sgm", cost={"name": "sad", "window": 5}, **overrides)
    from rapnet.fused import sgm_winners_applies

    assert sgm_winners_applies(cfg)  # the fused branch is the one under test
    fast = StereoMatcher(cfg).compute(left, noisy, 0, 16).data
    slow = StereoMatcher(cfg, fast=False).compute(left, noisy, 0, 16).data
    np.testing.assert_array_equal(np.isnan(fast), np.isnan(slow))
    assert np.nanmax(np.abs(fast - slow)) < 1e-4
    assert np.nanmean(np.abs(fast[:, 16:] - 6) < 1) > 0.95


@pytest.mark.parametrize("preset", ["luo9s-onnx-sgm", "luo9c-onnx-sgm", "luo-onnx-roi"])
def test_a_learned_full_frame_is_the_region_path_s_volume_and_the_volume_chain_s_map(preset):
    """A ``luo-onnx`` SGM preset takes its whole frame as the ROI path takes a region (the
    cost's row maxima and column ranges with it, so the fused pass reads the volume once): the
    map is the general chain's on the registered cost's volume."""
    rng = np.random.default_rng(6)
    base = rng.integers(0, 256, (36, 96), dtype=np.uint8)
    left, right = base[:, :84], base[:, 5:89]
    fast = StereoMatcher.from_preset(preset)
    slow = StereoMatcher(fast.config, fast=False)
    got, want = fast.compute(left, right, 0, 16).data, slow.compute(left, right, 0, 16).data
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    assert np.nanmax(np.abs(got - want)) < 1e-4
    assert np.nanmean(np.abs(got[:, 16:] - 5) < 1) > 0.9


@pytest.mark.parametrize("preset,overrides", [
    ("sad", {}),
    ("census-sgm", {}),  # fast=False below: the general chain
    ("census-wta", {"refine": [{"name": "subpixel"}, {"name": "lr_check"}, {"name": "uniqueness"},
                               {"name": "median", "size": 3}, {"name": "border_fill"}]}),
])
def test_optimise_on_the_cost_volume_is_compute(preset, overrides):
    left, right = _pair()
    left = np.dstack([left, left // 2, left]).astype(np.uint8)  # colour: the guide is its grey image
    right = np.dstack([right, right // 2, right]).astype(np.uint8)
    m = StereoMatcher(load_config(preset, **overrides), fast=False)
    want = m.compute(left, right, 0, 12).data
    L, R = m.prepare(left, right)
    for img in (left, L):  # the raw left image or the prepared one: the same guide
        got = m.optimise(m.cost_volume(left, right, 0, 12), img).data
        np.testing.assert_array_equal(got, want)


def test_optimise_checks_its_inputs():
    left, right = _pair()
    m = StereoMatcher.from_preset("sad")
    cv = m.cost_volume(left, right, 0, 8)
    with pytest.raises(ShapeError, match="CostVolume"):
        m.optimise(cv.cost, left)
    with pytest.raises(ShapeError, match="does not match"):
        m.optimise(cv, left[:, :-1])
    with pytest.raises(ValueRangeError, match="x0"):
        m.optimise(cv, left, x0=-1)
