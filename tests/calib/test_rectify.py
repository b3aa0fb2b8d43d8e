import numpy as np
import pytest
import torch

from rapnet.calib.corners import detect_corners
from rapnet.calib.rectify import (CvRectifier, KorniaRectifier, RectificationMaps, rectified_calibration,
                                  stereo_rectify)
from rapnet.errors import CalibrationError, ShapeError
from rapnet.types import StereoCalibration


@pytest.fixture(scope="module")
def maps(result):
    return RectificationMaps.from_calibration(result.calib)


def test_cv_and_kornia_agree_by_default(maps, views):
    left = views.left[0].astype(np.float32)
    right = views.right[0].astype(np.float32)
    a_l, a_r = CvRectifier(maps).rectify_images(left, right)
    pair = KorniaRectifier(maps).rectify_pair(left, right)
    assert pair.left.dtype == np.float32
    assert np.abs(a_l - pair.left).max() < 1e-3
    assert np.abs(a_r - pair.right).max() < 1e-3
    assert a_l.std() > 10  # a real picture, not an empty one


def test_cv_and_kornia_agree_float32(maps, views):
    # float32 grids: coordinates carry ~1e-5 px rounding, at most a few 1e-3 grey levels
    # on the sharpest edges of a 0..255 image.
    left = views.left[1].astype(np.float32)
    right = views.right[1].astype(np.float32)
    a_l, a_r = CvRectifier(maps).rectify_images(left, right)
    pair = KorniaRectifier(maps, dtype=torch.float32).rectify_pair(left, right)
    assert np.abs(a_l - pair.left).max() < 1e-2 and np.abs(a_r - pair.right).max() < 1e-2
    assert np.abs(a_l - pair.left).mean() < 1e-4


def test_kornia_batches_and_colour(maps, views):
    imgs = np.stack([np.dstack([v, v[::-1], v[:, ::-1]]) for v in views.left[:2]]).astype(np.float32)
    t = torch.from_numpy(imgs.transpose(0, 3, 1, 2).copy())
    out_l, out_r = KorniaRectifier(maps, dtype=torch.float64)(t, t)
    assert out_l.shape == (2, 3, 240, 320) and out_l.dtype == torch.float64
    cv = CvRectifier(maps)
    a, _ = cv.rectify_images(imgs[1], imgs[1])
    np.testing.assert_allclose(out_l[1].numpy().transpose(1, 2, 0), a, atol=1e-3)


def test_rectified_rows_match(maps, views, board):
    # Corners detected in rectified images lie on the same rows.
    pair = CvRectifier(maps)(views.left[2], views.right[2])
    cl = detect_corners(pair.left, board)
    cr = detect_corners(pair.right, board)
    assert np.sqrt(np.mean((cl[:, 1] - cr[:, 1]) ** 2)) < 0.3
    assert np.all(cl[:, 0] - cr[:, 0] > 0)  # positive disparity: x_right = x_left - d


def test_rectified_calibration_carried(maps, rig):
    pair = CvRectifier(maps)(np.zeros((240, 320), np.uint8), np.zeros((240, 320), np.uint8))
    rc = pair.calibration
    assert pair.rectified and rc.is_rectified
    np.testing.assert_allclose(rc.K1, maps.calib.P1[:, :3])
    np.testing.assert_array_equal(rc.R, np.eye(3))
    assert rc.T[0] == pytest.approx(-rc.baseline_m) and np.all(rc.D1 == 0)
    assert rc.baseline_m == pytest.approx(np.linalg.norm(rig.calib.T), rel=0.01)
    assert rc.focal_px == maps.calib.P1[0, 0]
    # Q reprojects a disparity to the depth z = f * B / d
    d = 20.0
    X = rc.Q @ np.array([100.0, 80.0, d, 1.0])
    assert X[2] / X[3] == pytest.approx(rc.focal_px * rc.baseline_m / d, rel=1e-9)


def test_wrong_resolution(maps):
    img = np.zeros((480, 640), np.uint8)
    with pytest.raises(CalibrationError, match="calibration is for 320x240 images, the images are 640x480"):
        CvRectifier(maps)(img, img)
    t = torch.zeros(1, 1, 480, 640)
    with pytest.raises(CalibrationError, match="320x240"):
        KorniaRectifier(maps)(t, t)
    with pytest.raises(ShapeError, match=r"\(B, C, H, W\)"):
        KorniaRectifier(maps)(t[0], t[0])


def test_ideal_rig_is_identity():
    c = StereoCalibration.ideal(64, 48, 60.0, 0.05)
    unrect = StereoCalibration(c.K1, c.D1, c.K2, c.D2, c.R, c.T, c.image_size)
    rc = stereo_rectify(unrect, alpha=0.0)
    maps = RectificationMaps.from_calibration(rc)
    x, y = np.meshgrid(np.arange(64), np.arange(48))
    np.testing.assert_allclose(maps.map1x, x, atol=1e-3)
    np.testing.assert_allclose(maps.map2y, y, atol=1e-3)
    assert rectified_calibration(rc).baseline_m == pytest.approx(0.05)


def test_rectified_calibration_needs_rectification():
    c = StereoCalibration.ideal(64, 48, 60.0, 0.05)
    with pytest.raises(CalibrationError, match="stereo_rectify"):
        rectified_calibration(StereoCalibration(c.K1, c.D1, c.K2, c.D2, c.R, c.T, c.image_size))


def test_rig_file_for_another_resolution(result, tmp_path):
    from rapnet.io.calibration import save_calibration

    save_calibration(tmp_path / "rig.yaml", result.calib)
    maps = RectificationMaps.from_file(tmp_path / "rig.yaml", (320, 240))
    np.testing.assert_allclose(maps.calib.P2, result.calib.P2, atol=1e-9)
    with pytest.raises(CalibrationError, match="calibration for 320x240 images, the frames are 640x480"):
        RectificationMaps.from_file(tmp_path / "rig.yaml", (640, 480))


def test_fixed_point_uint8_close_to_float(maps, views):
    a = CvRectifier(maps).rectify_images(views.left[0], views.right[0])
    b = CvRectifier(maps, fixed_point=True).rectify_images(views.left[0], views.right[0])
    diff = np.abs(a[0].astype(int) - b[0].astype(int))
    assert diff.max() <= 8 and diff.mean() < 0.2
    # float frames keep the exact float maps
    f = CvRectifier(maps, fixed_point=True).rectify_images(views.left[0].astype(np.float32),
                                                             views.right[0].astype(np.float32))
    np.testing.assert_array_equal(f[0], CvRectifier(maps).rectify_images(views.left[0].astype(np.float32),
                                                                         views.right[0].astype(np.float32))[0])
