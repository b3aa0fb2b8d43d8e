import numpy as np
import pytest

from rapnet.calib.calibrate import CalibrationOptions, calibrate_stereo, detect_views, flag_outliers
from rapnet.calib.corners import Board
from rapnet.calib.rectify import epipolar_rms
from rapnet.errors import CalibrationError, ConfigError, ShapeError


def test_figures_on_known_rig(result, rig):
    """Focal within 0.5 %, baseline within 1 %, rectified rows within 0.3 px RMS."""
    c, t = result.calib, rig.calib
    for est, true in ((c.K1[0, 0], t.K1[0, 0]), (c.K1[1, 1], t.K1[1, 1]),
                      (c.K2[0, 0], t.K2[0, 0]), (c.K2[1, 1], t.K2[1, 1])):
        assert est == pytest.approx(true, rel=0.005)
    assert np.linalg.norm(c.T) == pytest.approx(np.linalg.norm(t.T), rel=0.01)
    assert c.baseline_m == pytest.approx(np.linalg.norm(t.T), rel=0.01)
    np.testing.assert_allclose(c.R, t.R, atol=2e-3)
    rms, per_view = epipolar_rms(c, result.corners_left, result.corners_right)
    assert rms < 0.3 and per_view.shape == (10,)
    assert result.rms_px < 0.3 and result.per_view_px.shape == (10, 2)
    assert c.is_rectified and result.outliers == []


def test_rectification_aligns_true_corners(result, views):
    # The true (noise-free) projections land on the same rectified row.
    rms, _ = epipolar_rms(result.calib, views.corners_left, views.corners_right)
    assert rms < 0.05


def test_left_right_count_mismatch(views, board):
    with pytest.raises(ShapeError, match="10 left views but 9 right views"):
        detect_views(views.left, views.right[:9], board)


def test_sizes_differ(views, board):
    small = [v[:200, :300] for v in views.right]
    with pytest.raises(ShapeError, match="left is 320x240, right is 300x200"):
        detect_views(views.left, small, board)
    mixed = list(views.left)
    mixed[3] = mixed[3][:200]
    with pytest.raises(ShapeError, match="view003 is 320x200"):
        detect_views(mixed, [v[:200] if i == 3 else v for i, v in enumerate(views.right)], board)


def test_no_corners_names_views(views, board):
    blank = [np.full_like(v, 128) for v in views.left[:3]]
    with pytest.raises(CalibrationError, match=r"view000, view001, view002"):
        detect_views(blank, blank, board, names=["view000", "view001", "view002"])


def test_wrong_board_size_hint(views):
    # The board has 9x6 inner corners; someone counted squares (10x7).
    with pytest.raises(CalibrationError, match="use --board 9x6"):
        detect_views(views.left[:2], views.right[:2], Board(10, 7, 0.02))


def test_too_few_views(detections, board):
    det = type(detections)(detections.names[:3], detections.left[:3], detections.right[:3], detections.image_size)
    with pytest.raises(CalibrationError, match="only 3 views"):
        calibrate_stereo(det, board)


def test_outlier_flagged_and_dropped(detections, board, rig):
    rng = np.random.default_rng(5)
    left = list(detections.left)
    left[4] = left[4] + rng.normal(0, 1.5, left[4].shape).astype(np.float32)  # a bad view
    det = type(detections)(detections.names, left, detections.right, detections.image_size)
    res = calibrate_stereo(det, board)
    assert res.outliers == ["view004"]
    res2 = calibrate_stereo(det, board, drop_outliers=True)
    assert res2.dropped == ["view004"] and "view004" not in res2.names and res2.outliers == []
    assert res2.rms_px < res.rms_px
    assert res2.calib.K1[0, 0] == pytest.approx(rig.calib.K1[0, 0], rel=0.005)


def test_flag_outliers_rule():
    err = np.array([[0.2, 0.2], [0.25, 0.2], [0.2, 1.0], [0.22, 0.21]])
    np.testing.assert_array_equal(flag_outliers(err, 2.0, 0.3), [False, False, True, False])
    # Errors all tiny: twice the median is not enough without the floor.
    np.testing.assert_array_equal(flag_outliers(err / 10, 2.0, 0.3), [False] * 4)


def test_swapped_cameras_rejected(detections, board):
    det = type(detections)(detections.names, detections.right, detections.left, detections.image_size)
    with pytest.raises(CalibrationError, match="swap the left and right"):
        calibrate_stereo(det, board)


def test_options_validated():
    with pytest.raises(ConfigError, match="corner_method"):
        CalibrationOptions(corner_method="magic")
    with pytest.raises(ConfigError, match="alpha"):
        CalibrationOptions(alpha=2.0)


def test_only_the_bad_view_is_dropped(detections, board):
    # The right frame of view 7 was taken a moment late: its board moved by (2.5, 1.5) px.
    # That view pulls the fit, so its neighbours' errors grow too; dropping one view at a
    # time removes it alone.
    right = list(detections.right)
    right[7] = right[7] + np.array([2.5, 1.5], np.float32)
    det = type(detections)(detections.names, detections.left, right, detections.image_size)
    assert "view007" in calibrate_stereo(det, board).outliers
    res = calibrate_stereo(det, board, drop_outliers=True)
    assert res.dropped == ["view007"] and len(res.names) == 9 and res.rms_px < 0.3


def test_views_without_board_are_skipped(views, board, rig):
    right = list(views.right)
    right[2] = np.full_like(right[2], 100)  # the board left the right camera's view
    det = detect_views(views.left, right, board)
    assert det.skipped() == {"view002": "board not found in right"} and len(det.usable) == 9
    res = calibrate_stereo(det, board)
    assert "view002" not in res.names and res.skipped == {"view002": "board not found in right"}
    assert res.calib.baseline_m == pytest.approx(np.linalg.norm(rig.calib.T), rel=0.01)
