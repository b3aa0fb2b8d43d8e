import math

import numpy as np
import pytest

from rapnet.errors import ShapeError
from rapnet.metrics import (
    METRIC_KEYS,
    bad_pixel_rate,
    d1,
    density,
    epe,
    evaluate,
    fill_missing,
    mse,
    rmse,
    ssim,
)
from rapnet.types import Disparity

NAN = np.nan

# 3x3 example: 8 known pixels (gt[2, 2] unknown), one missing estimate (est[0, 2]).
GT = np.array([[10.0, 10.0, 10.0],
               [20.0, 20.0, 20.0],
               [40.0, 40.0, NAN]])
EST = np.array([[10.0, 10.4, NAN],
                [20.7, 21.5, 23.0],
                [45.0, 42.5, 99.0]])
# abs errors on known pixels: 0, 0.4, missing, 0.7, 1.5, 3, 5, 2.5


def test_bad_rates_hand_computed():
    assert bad_pixel_rate(EST, GT, 0.5) == pytest.approx(100 * 6 / 8)  # 0.7 1.5 3 5 2.5 + missing
    assert bad_pixel_rate(EST, GT, 1.0) == pytest.approx(100 * 5 / 8)
    assert bad_pixel_rate(EST, GT, 2.0) == pytest.approx(100 * 4 / 8)
    assert bad_pixel_rate(EST, GT, 4.0) == pytest.approx(100 * 2 / 8)  # 5 + missing


def test_missing_counts_as_bad_and_unknown_gt_is_ignored():
    est = GT.copy()
    est[2, 2] = 1000.0  # unknown gt: whatever is estimated there does not matter
    assert bad_pixel_rate(est, GT, 0.5) == 0.0
    est[0, 0] = NAN
    assert bad_pixel_rate(est, GT, 100.0) == pytest.approx(100 / 8)
    assert density(est, GT) == pytest.approx(100 * 7 / 8)


def test_error_means_over_pixels_with_estimates():
    errs = np.array([0, 0.4, 0.7, 1.5, 3, 5, 2.5])
    assert epe(EST, GT) == pytest.approx(errs.mean())
    assert mse(EST, GT) == pytest.approx(np.mean(errs**2))
    assert rmse(EST, GT) == pytest.approx(math.sqrt(np.mean(errs**2)))
    assert density(EST, GT) == pytest.approx(100 * 7 / 8)


def test_d1_needs_both_3px_and_5_percent():
    gt = np.array([[10.0, 10.0, 100.0, 100.0]])
    est = np.array([[13.5, NAN, 104.0, 106.0]])
    # 3.5 px > 3 and > 0.5 (bad); missing (bad); 4 px > 3 but < 5 px (good); 6 px (bad)
    assert d1(est, gt) == pytest.approx(75.0)


def test_nonocc_keys_and_values():
    nonocc = np.array([[True, True, True],
                       [True, False, False],
                       [False, False, True]])
    out = evaluate(EST, GT, nonocc)
    assert set(out) == set(METRIC_KEYS) | {f"{k}_nonocc" for k in METRIC_KEYS}
    # evaluated nonocc pixels: (0,0) 0, (0,1) 0.4, (0,2) missing, (1,0) 0.7; (2,2) has no gt
    assert out["bad_0.5_nonocc"] == pytest.approx(50.0)
    assert out["bad_1_nonocc"] == pytest.approx(25.0)
    assert out["density_nonocc"] == pytest.approx(75.0)
    assert out["epe_nonocc"] == pytest.approx((0 + 0.4 + 0.7) / 3)
    assert out["bad_2"] == pytest.approx(50.0)
    assert "bad_2_nonocc" not in evaluate(EST, GT)


def test_accepts_disparity_and_checks_shapes():
    assert bad_pixel_rate(Disparity(EST.astype(np.float32)), GT, 2.0) == pytest.approx(50.0)
    with pytest.raises(ShapeError, match=r"estimate shape \(2, 2\) differs"):
        evaluate(np.zeros((2, 2)), GT)
    with pytest.raises(ShapeError, match="mask shape"):
        evaluate(EST, GT, np.ones((2, 3), bool))


def test_no_known_pixel_gives_nan():
    gt = np.full((2, 2), np.inf)
    out = evaluate(np.zeros((2, 2)), gt)
    assert all(math.isnan(v) for v in out.values())


def test_fill_missing_takes_background():
    est = np.array([[NAN, 4.0, NAN, NAN, 2.0, NAN],
                    [NAN, NAN, NAN, NAN, NAN, NAN]])
    np.testing.assert_array_equal(fill_missing(est), [[4, 4, 2, 2, 2, 2], [0, 0, 0, 0, 0, 0]])


def test_ssim_identity_and_ordering(rng):
    gt = np.cumsum(rng.uniform(0, 1, (24, 24)), axis=1)
    gt[3:6, 3:6] = NAN
    assert ssim(gt, gt) == pytest.approx(1.0)
    small = gt + 0.1 * rng.standard_normal(gt.shape)
    large = gt + 2.0 * rng.standard_normal(gt.shape)
    assert 1.0 > ssim(small, gt) > ssim(large, gt)
    # unknown gt does not leak: changing the estimate there changes nothing
    other = gt.copy()
    other[np.isnan(gt)] = 1e6
    assert ssim(np.where(np.isnan(gt), 0.0, gt), gt) == pytest.approx(ssim(other, gt))


def test_ssim_holes_are_filled_by_background():
    gt = np.tile(np.array([5.0] * 6 + [9.0] * 6), (12, 1))
    est = gt.copy()
    est[:, 6] = NAN  # a hole at the step: filled with the background (5)
    filled = gt.copy()
    filled[:, 6] = 5.0
    assert ssim(est, gt) == pytest.approx(ssim(filled, gt))
    assert ssim(est, gt) < 1.0
