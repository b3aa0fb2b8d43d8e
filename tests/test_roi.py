"""ROI matching: inside the box it equals the full frame (same method, same range)."""

from __future__ import annotations

import numpy as np
import pytest
import rapnet_tests_onnx_nets  # registered by tests/conftest.py

from rapnet.fused import sgm_winners_applies
from rapnet.roi import (BoxError, DepthRangeError, Margin, chain_margin, check_box,
                        disparity_search_range, match_roi, match_roi_depth)
from rapnet.stereo import StereoMatcher
from rapnet.types import StereoCalibration


BOXES = [((40, 10, 30, 20), (2, 14)),   # inside
         ((0, 0, 25, 15), (0, 20)),     # top-left corner: matches leave the image
         ((95, 45, 25, 15), (3, 10)),   # bottom-right corner
         ((5, 30, 10, 10), (0, 30))]    # narrower than the disparity range


@pytest.fixture(scope="module")
def pair():
    rng = np.random.default_rng(1)
    base = rng.integers(0, 256, (60, 140), dtype=np.uint8)
    return np.ascontiguousarray(base[:, 10:130]), np.ascontiguousarray(base[:, 16:136])  # d = 6


@pytest.fixture(scope="module")
def onnx_model(tmp_path_factory):
    pytest.importorskip("torch")
    return rapnet_tests_onnx_nets.export_model(tmp_path_factory.mktemp("roi") / "m.onnx")[1]


def _inside(disp, box):
    x, y, w, h = box
    return disp[y:y + h, x:x + w]


def _check_outside_nan(disp, box):
    x, y, w, h = box
    m = np.ones(disp.shape, bool)
    m[y:y + h, x:x + w] = False
    assert np.isnan(disp[m]).all()


@pytest.mark.parametrize("preset", ["sad", "ssd", "zsad", "lssad", "ncc", "census-wta"])
def test_classical_equals_full_frame_exactly(pair, preset):
    left, right = pair
    m = StereoMatcher.from_preset(preset)
    for box, (a, b) in BOXES:
        full = m.compute(left, right, a, b).data
        roi = match_roi(m, left, right, box, a, b).disparity.data
        assert np.array_equal(_inside(roi, box), _inside(full, box), equal_nan=True), (preset, box)
        _check_outside_nan(roi, box)


def test_refinement_steps_equal_full_frame(pair):
    """LR check and median read beyond the box: the margin covers them."""
    left, right = pair
    m = StereoMatcher.from_preset("sad", refine=[{"name": "subpixel"}, {"name": "lr_check"},
                                                 {"name": "median", "size": 3}])
    for box, (a, b) in BOXES:
        full = m.compute(left, right, a, b).data
        roi = match_roi(m, left, right, box, a, b).disparity.data
        assert np.array_equal(_inside(roi, box), _inside(full, box), equal_nan=True), box


def test_learned_onnx_wta_equals_full_frame(pair, onnx_model):
    left, right = pair
    wta = StereoMatcher.from_preset("luo-onnx-wta", cost={"model": str(onnx_model)}, refine=[])
    preset = StereoMatcher.from_preset("luo-onnx-wta", cost={"model": str(onnx_model)})
    for box, (a, b) in BOXES:
        full = wta.compute(left, right, a, b).data
        roi = match_roi(wta, left, right, box, a, b).disparity.data
        assert np.array_equal(_inside(roi, box), _inside(full, box), equal_nan=True), box
        # with subpixel + LR check: same pixels valid, values to float rounding
        full = _inside(preset.compute(left, right, a, b).data, box)
        roi = _inside(match_roi(preset, left, right, box, a, b).disparity.data, box)
        assert np.array_equal(np.isnan(roi), np.isnan(full))
        assert np.nanmax(np.abs(roi - full)) < 1e-4


def test_sgm_runs_and_stays_in_box(pair):
    """SGM paths start at the crop border, so only the layout is exact (see rapnet.roi)."""
    left, right = pair
    m = StereoMatcher.from_preset("census-sgm")
    box = (40, 10, 30, 20)
    r = match_roi(m, left, right, box, 2, 14, extra_margin=8)
    _check_outside_nan(r.disparity.data, box)
    inside = _inside(r.disparity.data, box)
    assert np.nanmedian(inside) == pytest.approx(6.0, abs=0.5)


@pytest.mark.parametrize("overrides", [{}, {"refine": [{"name": "subpixel"}], "optimise": {"paths": 4}},
                                       {"refine": [{"name": "lr_check"}, {"name": "median", "size": 3}]}])
def test_fused_sgm_chain_equals_the_general_chain(pair, onnx_model, overrides):
    """The ROI path's fused SGM + winners gives what StereoMatcher's chain gives on that volume."""
    left, right = pair
    fast = StereoMatcher.from_preset("luo-onnx-sgm", cost={"model": str(onnx_model)}, **overrides)
    assert sgm_winners_applies(fast.config)
    slow = StereoMatcher(fast.config, fast=False)
    for box, (a, b) in BOXES:
        got = match_roi(fast, left, right, box, a, b).disparity.data
        ref = match_roi(slow, left, right, box, a, b).disparity.data
        assert np.array_equal(np.isnan(got), np.isnan(ref)), box
        assert np.nanmax(np.abs(got - ref)) < 1e-4, box


def test_onnx_region_needs_no_tower_margin(pair, onnx_model):
    """Features read context from the full image: the region is the box plus aggregation and refinement reach."""
    left, right = pair
    m = StereoMatcher.from_preset("luo-onnx-sgm", cost={"model": str(onnx_model), "aggregate": 3},
                                  refine=[{"name": "subpixel"}])
    r = match_roi(m, left, right, (40, 10, 30, 20), 2, 14)
    assert r.left_window == (39, 9, 32, 22)
    assert r.right_window == (39 - 13, 9, 32 + 13 - 2, 22)
    r = match_roi(m, left, right, (40, 10, 30, 20), 2, 14, extra_margin=3)
    assert r.left_window == (36, 6, 38, 28)


@pytest.mark.parametrize("preset", ["luo-onnx-wta", "luo-onnx-sgm"])
def test_onnx_border_fill_works_in_image_columns(onnx_model, preset):
    """border_fill's band and its x - d < 0 test are image columns, not the region's."""
    rng = np.random.default_rng(5)
    left, right = (rng.integers(0, 256, (40, 120), dtype=np.uint8) for _ in range(2))  # no true match
    box, (a, b) = (50, 8, 30, 20), (2, 14)
    m = StereoMatcher.from_preset(preset, cost={"model": str(onnx_model)}, refine=[{"name": "border_fill"}])
    got = _inside(match_roi(m, left, right, box, a, b).disparity.data, box)
    if preset == "luo-onnx-wta":  # a local chain: border_fill keeps every box pixel (x >= d_max)
        want = _inside(m.compute(left, right, a, b).data, box)
        assert np.array_equal(got, want, equal_nan=True)
    plain = StereoMatcher.from_preset(preset, cost={"model": str(onnx_model)}, refine=[])
    assert np.array_equal(got, _inside(match_roi(plain, left, right, box, a, b).disparity.data, box),
                          equal_nan=True)


def test_lr_check_without_roi_margin(pair, onnx_model):
    """roi_margin: false keeps the region at the box; the check is exact where the right view's candidates are inside."""
    left, right = pair
    refine = [{"name": "lr_check", "roi_margin": False}]
    m = StereoMatcher.from_preset("luo-onnx-wta", cost={"model": str(onnx_model)}, refine=refine)
    exact = StereoMatcher.from_preset("luo-onnx-wta", cost={"model": str(onnx_model)}, refine=[{"name": "lr_check"}])
    wta = StereoMatcher.from_preset("luo-onnx-wta", cost={"model": str(onnx_model)}, refine=[])
    assert chain_margin(m.config, 2, 14) == chain_margin(wta.config, 2, 14)
    checked = 0
    for box, (a, b) in BOXES:
        r = match_roi(m, left, right, box, a, b)
        assert r.left_window == match_roi(wta, left, right, box, a, b).left_window
        got, full = _inside(r.disparity.data, box), _inside(exact.compute(left, right, a, b).data, box)
        d = _inside(wta.compute(left, right, a, b).data, box)
        x = np.arange(box[0], box[0] + box[2])[None] - r.left_window[0]   # region columns
        xr = x - d                                   # the right pixel each box pixel matches
        inside = (xr + a >= 0) & (xr + b - 1 < r.left_window[2])  # all its candidates in the region
        inside |= (xr + a >= 0) & (sum(r.left_window[::2]) == left.shape[1])  # (or the image ends there)
        assert np.array_equal(got[inside], full[inside], equal_nan=True), box
        checked += int(inside.sum())
    assert checked > 1000
    with pytest.raises(Exception, match="roi_margin must be true or false"):
        StereoMatcher.from_preset("sad", refine=[{"name": "lr_check", "roi_margin": "no"}])


def test_windows_cover_the_reach(pair):
    left, right = pair
    m = StereoMatcher.from_preset("sad")  # 9x9 window: reach 4
    assert chain_margin(m.config, 2, 14) == Margin(4, 4, 4)
    lr = StereoMatcher.from_preset("sad", refine=[{"name": "lr_check"}])
    assert chain_margin(lr.config, 2, 14) == Margin(4 + 13, 4 + 11, 4)
    r = match_roi(m, left, right, (40, 10, 30, 20), 2, 14)
    assert r.left_window == (40 - 4 - 13, 6, 30 + 4 + 4 + 13, 28)


def test_bad_boxes(pair):
    left, right = pair
    m = StereoMatcher.from_preset("sad")
    with pytest.raises(BoxError, match="empty"):
        match_roi(m, left, right, (10, 10, 0, 5), 0, 8)
    with pytest.raises(BoxError, match="leaves the 120x60 image"):
        match_roi(m, left, right, (100, 10, 30, 5), 0, 8)
    with pytest.raises(BoxError, match="leaves"):
        check_box((-1, 0, 5, 5), (60, 120))
    with pytest.raises(BoxError, match="integer"):
        check_box((1.5, 0, 5, 5), (60, 120))
    with pytest.raises(BoxError, match=r"\(x, y, w, h\)"):
        check_box((1, 2, 3), (60, 120))


def test_disparity_search_range():
    calib = StereoCalibration.ideal(640, 480, 70.0, 0.06)  # f = 457.0 px, T*f = 27.42 px m
    tf = calib.focal_px * calib.baseline_m
    d_min, d_max = disparity_search_range(calib, 0.3, 0.8)
    assert d_min == int(np.floor(tf / 0.8)) and d_max == int(np.ceil(tf / 0.3)) + 1
    with pytest.raises(DepthRangeError, match="0 < z_min < z_max"):
        disparity_search_range(calib, 0.8, 0.3)
    with pytest.raises(DepthRangeError, match="0 < z_min < z_max"):
        disparity_search_range(calib, 0.0, 0.3)
    with pytest.raises(DepthRangeError, match="beyond the rig's reach"):
        disparity_search_range(calib, 40.0, 80.0)
    with pytest.raises(DepthRangeError, match="does not fit"):
        disparity_search_range(calib, 0.01, 0.5)


def test_match_roi_depth(pair):
    left, right = pair
    calib = StereoCalibration.ideal(120, 60, 70.0, 0.06)  # T*f = 5.14 px m
    m = StereoMatcher.from_preset("sad")
    r = match_roi_depth(m, left, right, (40, 10, 30, 20), calib, 0.5, 2.0)
    assert (r.d_min, r.d_max) == (2, 12)
    assert np.nanmedian(_inside(r.disparity.data, (40, 10, 30, 20))) == 6.0
    with pytest.raises(DepthRangeError):
        match_roi_depth(m, left, right, (40, 10, 30, 20), calib, 0.01, 2.0)


def test_roi_command(tmp_path, pair):
    import cv2

    from rapnet.cli import main
    from rapnet.io import read_disparity

    left, right = pair
    cv2.imwrite(str(tmp_path / "l.png"), left)
    cv2.imwrite(str(tmp_path / "r.png"), right)
    out = tmp_path / "d.pfm"
    assert main(["roi", str(tmp_path / "l.png"), str(tmp_path / "r.png"), "--box", "40,10,30,20",
                 "--method", "sad", "--dmin", "2", "--ndisp", "12", "--out", str(out)]) == 0
    d = read_disparity(out)
    full = StereoMatcher.from_preset("sad").compute(left, right, 2, 14).data
    assert np.array_equal(d[10:30, 40:70], full[10:30, 40:70]) and np.isnan(d[:10]).all()
    assert main(["roi", str(tmp_path / "l.png"), str(tmp_path / "r.png"), "--box", "40,10,0,20",
                 "--method", "sad"]) == 2  # BoxError -> exit 2 with a message


def test_the_roi_path_returns_the_costs_own_winners_beside_sgm(pair, onnx_model):
    """unary=True: the region volume's sub-pixel winners, as the wta preset of that cost gives them."""
    left, right = pair
    box, (a, b) = (40, 10, 30, 20), (2, 14)
    cost = {"model": str(onnx_model), "aggregate": 3}
    sgm = StereoMatcher.from_preset("luo-onnx-sgm", cost=cost)
    r = match_roi(sgm, left, right, box, a, b, unary=True)
    assert match_roi(sgm, left, right, box, a, b).unary is None
    _check_outside_nan(r.unary, box)
    assert np.array_equal(r.disparity.data, match_roi(sgm, left, right, box, a, b).disparity.data, equal_nan=True)
    wta = StereoMatcher.from_preset("luo-onnx-wta", cost=cost, refine=[{"name": "subpixel", "method": "parabola"}])
    want = _inside(match_roi(wta, left, right, box, a, b).disparity.data, box)
    assert np.nanmax(np.abs(_inside(r.unary, box) - want)) < 1e-4
    assert np.nanmedian(np.abs(_inside(r.unary, box) - 6)) < 0.5   # the pair's true disparity
