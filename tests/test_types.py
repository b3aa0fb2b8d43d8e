import numpy as np
import pytest

from rapnet.errors import CalibrationError, ShapeError, ValueRangeError
from rapnet.types import (
    CostVolume,
    Disparity,
    StereoCalibration,
    StereoPair,
    depth_to_disparity,
    disparity_to_depth,
)


def test_pair_size_mismatch():
    with pytest.raises(ShapeError, match=r"left \(4, 5\), right \(4, 6\)"):
        StereoPair(np.zeros((4, 5), np.uint8), np.zeros((4, 6), np.uint8))


def test_pair_nan_image():
    a = np.zeros((4, 5), np.float32)
    b = a.copy()
    b[1, 1] = np.nan
    with pytest.raises(ValueRangeError, match="NaN"):
        StereoPair(a, b)


def test_pair_calibration_resolution():
    c = StereoCalibration.ideal(640, 480, 70, 0.06)
    with pytest.raises(CalibrationError, match="640x480"):
        StereoPair(np.zeros((240, 320), np.uint8), np.zeros((240, 320), np.uint8), calibration=c)
    StereoPair(np.zeros((240, 320), np.uint8), np.zeros((240, 320), np.uint8), calibration=c.scaled(0.5))


def test_cost_volume_checks():
    with pytest.raises(ShapeError, match=r"\(H, W, D\)"):
        CostVolume(np.zeros((3, 3)))
    with pytest.raises(ValueRangeError, match="NaN"):
        CostVolume(np.full((2, 2, 2), np.nan))
    cv = CostVolume(np.zeros((2, 3, 4), np.float64), d_min=2)
    assert cv.cost.dtype == np.float32 and cv.d_max == 6
    np.testing.assert_array_equal(cv.disparities(), [2, 3, 4, 5])


def test_depth_round_trip_and_invalid():
    d = np.array([[10.0, 0.0, -1.0, np.nan]], np.float32)
    z = disparity_to_depth(d, 500.0, 0.06)
    assert z[0, 0] == pytest.approx(3.0) and np.isnan(z[0, 1:]).all()
    np.testing.assert_allclose(depth_to_disparity(z, 500.0, 0.06)[0, 0], 10.0)
    assert Disparity(d).density == pytest.approx(0.75)


def test_ideal_rig_and_disparity_range():
    c = StereoCalibration.ideal(640, 480, 70, 0.06)
    d_lo, d_hi = c.disparity_range(0.25, 0.6)
    assert d_lo == pytest.approx(c.focal_px * 0.06 / 0.6)
    assert d_hi == pytest.approx(c.focal_px * 0.06 / 0.25)
    with pytest.raises(ValueRangeError):
        c.disparity_range(0.6, 0.25)


def test_bad_calibration():
    with pytest.raises(CalibrationError, match="rotation"):
        StereoCalibration(np.eye(3), np.zeros(5), np.eye(3), np.zeros(5), 2 * np.eye(3), [0.1, 0, 0], (4, 4))
    with pytest.raises(CalibrationError, match="K1"):
        StereoCalibration(np.eye(2), np.zeros(5), np.eye(3), np.zeros(5), np.eye(3), [0.1, 0, 0], (4, 4))
