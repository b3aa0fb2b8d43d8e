"""The object held in front of the cameras: found by depth, located over the near depths only."""

import numpy as np
import pytest

from rapnet.perception.near import NearObjectDetector, locate_near
from rapnet.roi import Box
from rapnet.stereo import StereoMatcher
from rapnet.types import StereoCalibration

H, W, F, B = 120, 160, 100.0, 0.06


def _pair(near_d=30, far_d=12, box=(60, 40, 40, 30)):
    """A far textured plane (disparity far_d) with a textured square at disparity near_d."""
    rng = np.random.default_rng(3)
    far = rng.integers(0, 255, (H, W + 64), dtype=np.uint8)
    sq = rng.integers(0, 255, (box[3], box[2]), dtype=np.uint8)
    left = far[:, 32:32 + W].copy()
    right = far[:, 32 + far_d:32 + far_d + W].copy()
    x, y, w, h = box
    left[y:y + h, x:x + w] = sq
    right[y:y + h, x - near_d:x - near_d + w] = sq
    return np.dstack([left] * 3), np.dstack([right] * 3)


@pytest.fixture(scope="module")
def calib():
    import math

    c = StereoCalibration.ideal(W, H, math.degrees(2 * math.atan(W / 2 / F)), B)
    assert c.focal_px == pytest.approx(F)
    return c


def test_finds_the_near_square_and_its_depth(calib):
    left, right = _pair()
    det = NearObjectDetector(calib, z_near=(0.1, 0.3), z_far=0.8, method="census-sgm", scale=1.0, min_area_px=100)
    det.set_right(right)
    (d,) = det.detect(left)
    b = d.box
    assert abs(b.x - 60) <= 6 and abs(b.y - 40) <= 6 and abs(b.w - 40) <= 10 and abs(b.h - 30) <= 10
    fix = locate_near(StereoMatcher.from_preset("census-sgm"), left, right, b, calib, (0.1, 0.3))
    assert fix.centre_cam_m[2] == pytest.approx(F * B / 30, abs=0.005)


def test_ignore_and_accept_leave_the_square_out(calib):
    left, right = _pair()
    det = NearObjectDetector(calib, z_near=(0.1, 0.3), z_far=0.8, scale=1.0, min_area_px=100,
                             ignore=lambda p: np.ones(len(p), bool))
    det.set_right(right)
    assert det.detect(left) == []
    det = NearObjectDetector(calib, z_near=(0.1, 0.3), z_far=0.8, scale=1.0, min_area_px=100,
                             accept=lambda c: False)
    det.set_right(right)
    assert det.detect(left) == []


def test_nothing_near_and_no_right_image(calib):
    left, right = _pair(near_d=12)                    # the square lies in the far plane
    det = NearObjectDetector(calib, z_near=(0.1, 0.3), z_far=0.8, scale=1.0)
    with pytest.raises(Exception, match="set_right"):
        det.detect(left)
    det.set_right(right)
    assert det.detect(left) == []
    assert locate_near(StereoMatcher.from_preset("sad"), left, right, Box(60, 40, 40, 30), calib, (0.1, 0.3)) is None
