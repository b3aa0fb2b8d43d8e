"""The hand-eye marker locator: known answers on drawn pairs, and the simulated arm's marker."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import math

import cv2
import numpy as np
import pytest

from rapnet.errors import ConfigError
from rapnet.perception.marker import MarkerConfig, MarkerNotFound, load_marker_config, locate_marker
from rapnet.types import StereoCalibration

F, B, W, H = 400.0, 0.06, 320, 240
MAGENTA_BGR = (190, 10, 215)


def _pair(centre, radius=0.0045, hide_right=0.0, seed=0):
    """A rectified pair of a magenta disc (the sphere's outline) at ``centre`` (camera frame,
    m) over a noisy grey background, drawn 16x supersampled so edges are anti-aliased."""
    rng = np.random.default_rng(seed)
    cx, cy = (W - 1) / 2, (H - 1) / 2
    out = []
    for shift in (0.0, B):
        u = F * (centre[0] - shift) / centre[2] + cx
        v = F * centre[1] / centre[2] + cy
        s = 16
        big = np.full((H * s, W * s, 3), 110, np.uint8)
        cv2.circle(big, (int(round((u + 0.5) * s - 0.5)), int(round((v + 0.5) * s - 0.5))),
                   int(round(F * radius / centre[2] * s)), MAGENTA_BGR, -1)
        img = cv2.resize(big, (W, H), interpolation=cv2.INTER_AREA)
        if shift and hide_right:
            x0 = int(u - F * radius / centre[2] + hide_right * 2 * F * radius / centre[2])
            img[:, :x0] = 110                          # the left part of the disc is hidden
        out.append(np.clip(img + rng.normal(0, 2, img.shape), 0, 255).astype(np.uint8))
    return out


def _calib():
    cal = StereoCalibration.ideal(W, H, math.degrees(2 * math.atan(W / 2 / F)), B)
    assert cal.focal_px == pytest.approx(F) and cal.principal_point == pytest.approx(((W - 1) / 2, (H - 1) / 2))
    return cal


@pytest.mark.parametrize("centre", [(0.0, 0.0, 0.3), (0.04, -0.03, 0.25), (-0.05, 0.02, 0.4)])
def test_drawn_sphere_is_located_at_its_centre(centre):
    left, right = _pair(np.array(centre))
    fix = locate_marker(left, right, _calib(), 0.0045)
    err = np.linalg.norm(fix.centre_cam_m - centre)
    assert err < 0.0015 * centre[2] / 0.3                  # about 0.1 px of disparity
    assert fix.disparity == pytest.approx(F * B / centre[2], abs=0.1)


def test_not_seen_half_hidden_or_wrong_size_say_why():
    calib = _calib()
    grey = np.full((H, W, 3), 110, np.uint8)
    with pytest.raises(MarkerNotFound, match="no blob of the marker colour"):
        locate_marker(grey, grey, calib, 0.0045)
    left, _ = _pair(np.array([0.0, 0.0, 0.3]))
    with pytest.raises(MarkerNotFound, match="not in the right one"):
        locate_marker(left, grey, calib, 0.0045)
    left, right = _pair(np.array([0.0, 0.0, 0.3]), hide_right=0.45)
    with pytest.raises(MarkerNotFound, match="partly hidden"):
        locate_marker(left, right, calib, 0.0045)
    left, right = _pair(np.array([0.0, 0.0, 0.3]))
    with pytest.raises(MarkerNotFound, match="fits no 30 mm sphere"):
        locate_marker(left, right, calib, 0.015)           # a blob of the colour, but too small
    with pytest.raises(MarkerNotFound, match=r"not in the right one at depths 0.10..0.20 m"):
        locate_marker(left, right, calib, 0.0045, MarkerConfig(z_range_m=(0.1, 0.2)))   # 0.3 m: not searched


def test_config_is_validated_and_shipped_one_loads():
    assert load_marker_config().min_fill == pytest.approx(0.72)
    with pytest.raises(ConfigError, match="hue_deg"):
        MarkerConfig(hue_deg=(300.0, 400.0))
    with pytest.raises(ConfigError, match="z_range_m"):
        MarkerConfig(z_range_m=(0.5, 0.2))


def test_simulated_marker_is_located_within_a_millimetre_of_fk():
    from rapnet.arm.kinematics import fk_marker, ik
    from rapnet.sim import SimCell

    with SimCell(seed=4, bricks=6) as sim:                 # the 640x480 rig
        arm, T_cam_base = sim.cell.arm, np.linalg.inv(sim.T_base_cam)
        worst = 0.0
        for p, yaw in (([0.25, 0.05, 0.06], 0.3), ([0.21, -0.07, 0.10], -1.0), ([0.29, -0.02, 0.04], 2.0)):
            q = ik(arm, p, yaw)
            sim.set_arm(q)
            pair = sim.capture()
            truth = T_cam_base[:3, :3] @ fk_marker(arm, q) + T_cam_base[:3, 3]
            fix = locate_marker(pair.left, pair.right, pair.calibration, sim.tool.marker_radius)
            worst = max(worst, float(np.linalg.norm(fix.centre_cam_m - truth)))
        assert worst < 0.001
        sim.set_arm(sim.cell.view_pose)                    # parked out of the view: not seen
        pair = sim.capture()
        with pytest.raises(MarkerNotFound):
            locate_marker(pair.left, pair.right, pair.calibration, sim.tool.marker_radius)
