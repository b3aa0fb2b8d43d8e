"""Hand-eye from the tool's marker in the simulated cell, and using its result."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import dataclasses

import numpy as np
import pytest

from rapnet.arm.cell import load_transform
from rapnet.arm.handeye import collect_pairs, transform_error
from rapnet.arm.kinematics import Tool, fk_marker, load_arm
from rapnet.arm.marker_handeye import calibrate_marker, sim_handeye
from rapnet.errors import CalibrationError, ConfigError


def test_marker_fk_turns_with_the_tool_yaw():
    arm = load_arm()
    t = arm.tool()
    assert t.marker == pytest.approx((0.0, 0.0, 0.0745)) and t.marker_radius == pytest.approx(0.0045)
    arm2 = dataclasses.replace(arm, tools={"s": Tool(t.forward, t.down, (0.01, 0.0, 0.05), 0.004)}, default_tool="s")
    q = [0.4, 0.3, 0.2, np.pi / 2 - 0.4]                 # tool yaw = base + wrist = 90 deg
    from rapnet.arm.kinematics import fk

    p, _ = fk(arm2, q)
    assert fk_marker(arm2, q) == pytest.approx(p + [0.0, 0.01, 0.05])
    with pytest.raises(ConfigError, match="has no marker"):
        fk_marker(dataclasses.replace(arm, tools={"s": Tool(0.05, 0.07)}, default_tool="s"), q)
    with pytest.raises(ConfigError, match="diameter"):
        Tool(0.05, 0.07, (0, 0, 0.07), 0.0)


def test_collect_pairs_adds_the_marker_offset(recording_driver):
    arm = load_arm()
    d = recording_driver(arm)
    with d:
        pairs = collect_pairs(d, lambda _: np.zeros(3), [[0.25, 0.05, 0.06]], yaw=0.7,
                              marker=(0.01, 0.0, 0.07))
        p, yaw = d.pose()
    assert pairs.base[0] == pytest.approx(p + [0.01 * np.cos(yaw), 0.01 * np.sin(yaw), 0.07])


def test_tool_without_marker_is_refused(recording_driver):
    arm = load_arm()
    bare = dataclasses.replace(arm, tools={"s": Tool(0.05, 0.07)}, default_tool="s")
    with recording_driver(bare) as d, pytest.raises(ConfigError, match="no marker"):
        calibrate_marker(d, lambda: None, np.zeros((6, 3)))


def test_marker_never_seen_is_a_clear_error(recording_driver):
    from rapnet.types import StereoPair, StereoCalibration

    arm = load_arm()
    grey = np.full((120, 160, 3), 100, np.uint8)
    pair = StereoPair(grey, grey, rectified=True, calibration=StereoCalibration.ideal(160, 120, 70.0, 0.06))
    pts = [[0.2 + 0.01 * k, 0.0, 0.05] for k in range(6)]
    with recording_driver(arm) as d, pytest.raises(CalibrationError, match=r"located at only 0 of 6.*no blob"):
        calibrate_marker(d, lambda: pair, pts)


@pytest.mark.slow
def test_sim_handeye_recovers_the_mount_and_the_pick_loop_can_use_it(tmp_path):
    from rapnet.arm.handeye import write_transform
    from rapnet.sim import SimCell, default_sim_cell_path

    r = sim_handeye(n=12, seed=1)                        # 640x480, about 5 s
    assert len(r.pairs.base) >= 9 and r.fit.inliers.sum() >= 9
    assert r.fit.rms < 0.0005 and r.fit.max < 0.0015     # measured: RMS 0.18 mm, max 0.44 mm
    assert r.rot_err_deg < 0.2 and r.trans_err_m < 0.001  # measured: 0.044 deg, 0.25 mm
    write_transform(tmp_path / "T.yaml", r.fit)
    text = default_sim_cell_path().read_text()
    text = text.replace("arm: dobot_magician.yaml", f"arm: {default_sim_cell_path().parent / 'dobot_magician.yaml'}")
    text = text.replace("T_base_cam: sim_T_base_cam.yaml", f"T_base_cam: {tmp_path / 'T.yaml'}")
    (tmp_path / "cell.yaml").write_text(text)
    with SimCell(cell=tmp_path / "cell.yaml", seed=1, bricks=1, settle=False) as sim:
        assert np.allclose(sim.cell.T_base_cam, load_transform(tmp_path / "T.yaml"))   # what the loop uses
        assert not np.allclose(sim.cell.T_base_cam, sim.T_base_cam, atol=1e-6)          # not the truth
        deg, m = sim.calibration_error()
        assert (deg, m) == pytest.approx((r.rot_err_deg, r.trans_err_m), abs=1e-6)
        assert transform_error(sim.T_base_cam, r.T_true) == pytest.approx((0.0, 0.0), abs=1e-6)
