"""Unrectified pairs: undoing the true calibration gives back the ideal rectified views."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import numpy as np
import pytest

from rapnet.errors import ConfigError
from rapnet.render.config import BinConfig
from rapnet.render.distort import RawConfig, draw_raw_rig, raw_maps
from rapnet.render.renderer import StereoRenderer
from rapnet.render.rig import RenderRig
from rapnet.render.sample import render_sample
from rapnet.render.sensor import SensorConfig

RIG = RenderRig(160, 120, 80.0 / np.tan(np.radians(35.0)), 0.06)
CLEAN = SensorConfig(exposure=(1, 1), camera_gain_spread=0, white_balance_spread=0, camera_wb_spread=0,
                     gamma=(1, 1), blur_p=0, noise_read=(0, 0), noise_shot=(0, 0), jpeg_p=0)


def test_true_calibration_is_consistent():
    calib, info = draw_raw_rig(np.random.default_rng(4), RIG, RawConfig())
    assert np.linalg.norm(calib.T) == pytest.approx(RIG.baseline_m, rel=1e-9)
    assert abs(np.linalg.det(calib.R) - 1) < 1e-9
    assert np.degrees(np.arccos((np.trace(calib.R) - 1) / 2)) <= np.sqrt(3) * 1.0 + 1e-6
    # every raw pixel comes from inside the ideal image
    for K, D, R in ((calib.K1, calib.D1, np.eye(3)), (calib.K2, calib.D2, calib.R.T)):
        mx, my = raw_maps(RIG, K, D, R)
        assert mx.min() >= 0 and mx.max() <= RIG.width - 1 and my.min() >= 0 and my.max() <= RIG.height - 1
        ex, ey = raw_maps(RIG, K, D, R, step=1)
        assert np.abs(mx - ex).max() < 1e-3 and np.abs(my - ey).max() < 1e-3


def test_rectifying_raw_views_gives_the_ideal_views():
    with StereoRenderer(RIG.width, RIG.height) as r:
        s = render_sample(RIG, "bin", BinConfig(sensor=CLEAN), 2, 0, r, raw=RawConfig())
        s0 = render_sample(RIG, "bin", BinConfig(sensor=CLEAN), 2, 0, r)
    np.testing.assert_array_equal(s.left, s0.left)  # the raw draws do not change the sample
    c = s.raw["calib"]
    K = RIG.K
    for img, raw, Kc, Dc, R in ((s.left, s.raw["left"], c.K1, c.D1, np.eye(3)),
                                (s.right, s.raw["right"], c.K2, c.D2, c.R.T)):
        # OpenCV's rectify transform R maps raw rays to rectified rays: here R_ideal_raw
        m1, m2 = cv2.initUndistortRectifyMap(Kc, Dc, R, K, (RIG.width, RIG.height), cv2.CV_32FC1)
        back = cv2.remap(raw, m1, m2, cv2.INTER_LINEAR, borderValue=(0, 0, 0)).astype(np.float32)
        inside = (m1 >= 1) & (m1 <= RIG.width - 2) & (m2 >= 1) & (m2 <= RIG.height - 2)
        err = np.abs(back - img)[inside].mean()
        shifted = np.abs(np.roll(img.astype(np.float32), 1, axis=1) - img)[inside].mean()
        assert inside.mean() > 0.5
        assert err < 0.5 * shifted, (err, shifted)
    # raw depth: the raw left camera sits where the ideal one does, so depth values are shared
    fin = np.isfinite(s.raw["depth"])
    assert fin.mean() > 0.9
    assert np.isin(s.raw["depth"][fin], s.depth[np.isfinite(s.depth)]).all()


def test_bad_raw_config():
    with pytest.raises(ConfigError, match="rotation_deg"):
        RawConfig(rotation_deg=30)
