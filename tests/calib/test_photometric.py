import numpy as np
import pytest
import torch

from rapnet.calib.photometric import (PhotometricCorrection, fit_from_board_views, fit_gain_offset,
                                      fit_histogram, load_photometric, save_photometric)
from rapnet.calib.rectify import CvRectifier, KorniaRectifier, RectificationMaps
from rapnet.errors import FormatError, ShapeError, ValueRangeError


def test_fit_recovers_rig_response(views, result, rig, board):
    # The synthetic right camera answers 0.8 * left + 12; the fit inverts it.
    corr = fit_from_board_views(views.left, views.right, result.corners_left, result.corners_right, board)
    assert corr.gain[0] == pytest.approx(1 / rig.gain2, rel=0.02)
    assert corr.offset[0] == pytest.approx(-rig.offset2 / rig.gain2, abs=2.0)


def test_fit_exact_and_trimmed(rng):
    right = rng.uniform(0, 200, 500)
    left = 1.25 * right - 7.0
    left[:10] += 80  # occlusion-like outliers
    corr = fit_gain_offset(left, right)
    assert corr.gain[0] == pytest.approx(1.25, abs=1e-9) and corr.offset[0] == pytest.approx(-7.0, abs=1e-7)
    colour = fit_gain_offset(np.stack([left, 2 * right, right + 5], 1), np.stack([right] * 3, 1))
    assert colour.gain[1] == pytest.approx(2.0) and colour.offset[2] == pytest.approx(5.0)


def test_apply_numpy_and_torch_agree(rng):
    img = rng.uniform(0, 255, (6, 7)).astype(np.float32)
    for corr in (PhotometricCorrection((1.1,), (-3.0,)),
                 PhotometricCorrection(lut=tuple(np.sqrt(np.arange(256) / 255.0) * 255))):
        a = corr.apply(img)
        b = corr.apply_torch(torch.from_numpy(img)[None, None])[0, 0].numpy()
        np.testing.assert_allclose(a, b, atol=1e-3)
    u8 = PhotometricCorrection((2.0,), (0.0,)).apply(np.array([[100, 200]], np.uint8))
    np.testing.assert_array_equal(u8, [[200, 255]])


def test_histogram_matching(rng):
    left = rng.integers(20, 230, (40, 50)).astype(np.uint8)
    right = np.clip(np.round(0.7 * left.astype(np.float32) + 30), 0, 255).astype(np.uint8)
    corr = fit_histogram(left, right)
    assert corr.method == "histogram"
    assert np.abs(corr.apply(right).astype(int) - left.astype(int)).mean() < 1.0


def test_applied_with_rectification(result, views, board):
    corr = fit_from_board_views(views.left, views.right, result.corners_left, result.corners_right, board)
    maps = RectificationMaps.from_calibration(result.calib)
    l32, r32 = views.left[0].astype(np.float32), views.right[0].astype(np.float32)
    lr, rr = CvRectifier(maps, photometric=corr).rectify_images(l32, r32)
    pair = KorniaRectifier(maps, dtype=torch.float64, photometric=corr).rectify_pair(l32, r32)
    np.testing.assert_allclose(rr, pair.right, atol=1e-3)
    raw = CvRectifier(maps).rectify_images(l32, r32)[1]
    # Corrected right brightness now matches the left one's.
    assert abs(rr.mean() - lr.mean()) < 0.3 * abs(raw.mean() - lr.mean())


def test_save_load(tmp_path):
    corr = PhotometricCorrection((1.2, 1.0, 0.9), (1.0, 2.0, 3.0))
    save_photometric(tmp_path / "p.json", corr)
    assert load_photometric(tmp_path / "p.json") == corr
    (tmp_path / "bad.json").write_text('{"gain": [1], "offset": [0], "pickle": 1}')
    with pytest.raises(FormatError, match="unknown keys"):
        load_photometric(tmp_path / "bad.json")


def test_bad_input():
    with pytest.raises(ValueRangeError, match="positive"):
        PhotometricCorrection((0.0,), (0.0,))
    with pytest.raises(ShapeError, match="differ in shape"):
        fit_gain_offset(np.ones(3), np.ones(4))
    with pytest.raises(ValueRangeError, match="single grey level"):
        fit_gain_offset(np.arange(5.0), np.ones(5))
