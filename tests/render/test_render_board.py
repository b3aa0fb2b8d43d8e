"""The calibration board: detected corners land where the recorded 3-D corners project."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import numpy as np
import pytest

from rapnet.errors import RenderError
from rapnet.render.config import BoardConfig
from rapnet.render.distort import RawConfig
from rapnet.render.renderer import StereoRenderer
from rapnet.render.rig import RenderRig
from rapnet.render.sample import render_sample
from rapnet.render.sensor import SensorConfig

RIG = RenderRig(320, 240, 160.0 / np.tan(np.radians(35.0)), 0.06)
CLEAN = SensorConfig(exposure=(1, 1), camera_gain_spread=0, white_balance_spread=0, camera_wb_spread=0,
                     gamma=(1, 1), blur_p=0, noise_read=(0, 0), noise_shot=(0, 0), jpeg_p=0, supersample_p=1.0)
CFG = BoardConfig(inner_corners=(7, 5), square_m=0.03, distance_m=(0.35, 0.5), tilt_deg=(0, 30), sensor=CLEAN)


def _detect(img, pattern):
    g = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    ok, c = cv2.findChessboardCorners(g, pattern)
    assert ok, "board not found"
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    return cv2.cornerSubPix(g, c, (5, 5), (-1, -1), crit).reshape(-1, 2)


def _match(found, truth):  # OpenCV may report the corners in reverse order
    return min(np.linalg.norm(found - truth, axis=1).mean(), np.linalg.norm(found[::-1] - truth, axis=1).mean())


@pytest.fixture(scope="module")
def sample():
    with StereoRenderer(RIG.width, RIG.height) as r:
        return render_sample(RIG, "board", CFG, 3, 0, r, raw=RawConfig())


def test_board_corners_in_the_rectified_views(sample):
    (board,) = [o for o in sample.objects if o["class"] == "checkerboard"]
    C = np.array(board["corners_cam_m"])
    assert C.shape == (35, 3)
    # neighbouring corners are one square apart in 3-D
    assert np.linalg.norm(C[1] - C[0]) == pytest.approx(0.03, abs=1e-6)
    for img, shift in ((sample.left, 0.0), (sample.right, RIG.baseline_m)):
        uv = (C[:, :2] - [shift, 0]) / C[:, 2:] * RIG.focal_px + [(RIG.width - 1) / 2, (RIG.height - 1) / 2]
        assert _match(_detect(img, (7, 5)), uv) < 0.25
        if shift == 0.0:  # the depth map agrees with the corners (on the board's front face)
            u, v = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
            assert np.abs(sample.depth[v, u] - C[:, 2]).max() < 0.003


def test_board_corners_in_the_raw_views(sample):
    (board,) = [o for o in sample.objects if o["class"] == "checkerboard"]
    C = np.array(board["corners_cam_m"])
    c = sample.raw["calib"]
    proj, _ = cv2.projectPoints(C, np.zeros(3), np.zeros(3), c.K1, c.D1)
    assert _match(_detect(sample.raw["left"], (7, 5)), proj.reshape(-1, 2)) < 0.3
    rvec, _ = cv2.Rodrigues(c.R)
    proj_r, _ = cv2.projectPoints(C, rvec, c.T, c.K2, c.D2)
    assert _match(_detect(sample.raw["right"], (7, 5)), proj_r.reshape(-1, 2)) < 0.3


def test_board_out_of_view_is_an_error():
    with StereoRenderer(RIG.width, RIG.height) as r:
        with pytest.raises(RenderError, match="board out of view"):
            render_sample(RIG, "board", BoardConfig(distance_m=(0.06, 0.07), view_tries=3), 0, 0, r)
