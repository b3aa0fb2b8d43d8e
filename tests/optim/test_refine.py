"""WTA and refinement: subpixel fits, left-right check, uniqueness, median, hole filling."""

from __future__ import annotations

import numpy as np
import pytest

from rapnet.errors import ConfigError, ValueRangeError
from rapnet.optim import (fill_holes, lr_check, median_filter, right_wta_index, subpixel, uniqueness, wta,
                          wta_index)
from rapnet.types import CostVolume


def test_wta_and_all_inf_pixel():
    c = np.array([[[3, 1, 2], [np.inf, np.inf, np.inf]]], np.float32)
    d = wta(CostVolume(c, d_min=4))
    assert d.data[0, 0] == 5 and np.isnan(d.data[0, 1])


@pytest.mark.parametrize("true_d", [2.3, 1.8, 2.0, 2.45])
def test_parabola_recovers_a_parabola_minimum(true_d):
    ds = np.arange(5, dtype=np.float32)
    c = (3.0 * (ds - true_d) ** 2 + 1.0)[None, None, :]
    cv = CostVolume(c.astype(np.float32))
    got = subpixel(cv, wta_index(cv), "parabola")[0, 0]
    assert got == pytest.approx(true_d, abs=1e-5)


@pytest.mark.parametrize("true_d", [2.3, 1.7, 2.0])
def test_equiangular_recovers_a_v_minimum(true_d):
    ds = np.arange(5, dtype=np.float32)
    c = (2.0 * np.abs(ds - true_d))[None, None, :]
    cv = CostVolume(c.astype(np.float32))
    assert subpixel(cv, wta_index(cv), "equiangular")[0, 0] == pytest.approx(true_d, abs=1e-5)


def test_subpixel_keeps_ends_and_invalid():
    c = np.array([[[0, 1, 2], [2, 1, 0], [np.inf, np.inf, np.inf]]], np.float32)
    cv = CostVolume(c, d_min=1)
    out = subpixel(cv, wta_index(cv))
    assert out[0, 0] == 1 and out[0, 1] == 3 and np.isnan(out[0, 2])
    with pytest.raises(ConfigError, match="unknown subpixel method"):
        subpixel(cv, wta_index(cv), "cubic")


def _occlusion_volume():
    """A foreground bar at d=4 over background d=1: the band left of it is occluded."""
    rng = np.random.default_rng(0)
    W, H = 40, 6
    disp_left = np.ones((H, W), int)
    disp_left[:, 20:30] = 4
    D = 6
    # right image is the left scene warped: right(x - d(x)) = left(x), foreground wins
    scene = rng.integers(0, 256, (H, W + 10)).astype(np.float32)
    left = scene[:, :W]
    right = np.zeros_like(left)
    filled = np.zeros_like(left, bool)
    for d_val in (1, 4):  # paint background first, then foreground over it
        for x in range(W):
            if disp_left[0, x] == d_val and x - d_val >= 0:
                right[:, x - d_val] = left[:, x]
                filled[:, x - d_val] = True
    right[~filled] = rng.integers(0, 256, (~filled).sum())
    from rapnet.cost import compute_cost

    return compute_cost("sad", left, right, 0, D, window=1), disp_left


def test_lr_check_marks_the_occluded_band():
    cv, truth = _occlusion_volume()
    d = wta(cv).data
    checked = lr_check(d, cv, max_diff=0.5)
    # background pixels x = 17..19 map to right x' = 16..18, which the bar (x - 4 in 16..25) covers
    assert np.isnan(checked[:, 17:20]).all()
    # most visible pixels survive with their true disparity
    vis = np.zeros_like(truth, bool)
    vis[:, 1:17] = True
    vis[:, 20:40] = True
    kept = np.isfinite(checked) & vis
    assert kept.mean() / vis.mean() > 0.9
    np.testing.assert_array_equal(checked[kept], truth[kept])


def test_right_wta_reads_the_same_volume():
    c = np.full((1, 5, 3), 9.0, np.float32)
    c[0, :, 0] = 5.0
    c[0, 3, 2] = 0.0  # left x=3, d=2 -> right x=1
    c[0, :2, 2] = np.inf
    c[0, :1, 1] = np.inf
    idx = right_wta_index(CostVolume(c))
    assert idx[0, 1] == 2 and idx[0, 0] == 0


def test_uniqueness_rejects_ambiguous_pixels():
    c = np.array([[[1.0, 5.0, 5.0, 1.05], [1.0, 5.0, 5.0, 3.0]]], np.float32)
    cv = CostVolume(c)
    idx = wta_index(cv)
    out = uniqueness(wta(cv).data, cv, idx, ratio=0.2)
    assert np.isnan(out[0, 0]) and out[0, 1] == 0
    with pytest.raises(ValueRangeError, match="uniqueness ratio"):
        uniqueness(out, cv, idx, ratio=1.5)


def test_median_removes_an_outlier_and_keeps_holes():
    d = np.full((5, 5), 3.0, np.float32)
    d[2, 2] = 40.0
    d[0, 0] = np.nan
    out = median_filter(d, 3)
    assert out[2, 2] == 3.0 and np.isnan(out[0, 0])
    with pytest.raises(ValueRangeError, match="median size"):
        median_filter(d, 4)


def test_fill_holes_background_and_nearest():
    d = np.array([[5, np.nan, np.nan, np.nan, 2], [np.nan, 7, np.nan, np.nan, np.nan],
                  [np.nan] * 5], np.float32)
    bg = fill_holes(d, "background")
    np.testing.assert_array_equal(bg[0], [5, 2, 2, 2, 2])
    np.testing.assert_array_equal(bg[1], [7, 7, 7, 7, 7])
    assert np.isnan(bg[2]).all()
    near = fill_holes(d, "nearest")
    np.testing.assert_array_equal(near[0], [5, 5, 5, 2, 2])
    with pytest.raises(ConfigError, match="unknown hole filling"):
        fill_holes(d, "inpaint")
