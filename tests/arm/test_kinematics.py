import math

import numpy as np
import pytest

from rapnet.arm.kinematics import check_joints, fk, ik, load_arm
from rapnet.errors import ConfigError, UnreachableError


@pytest.fixture(scope="module")
def arm():
    return load_arm()


def test_config_is_read_in_metres_and_radians(arm):
    assert arm.rear_arm == pytest.approx(0.135) and arm.forearm == pytest.approx(0.147)
    assert arm.joints[1].lo == pytest.approx(math.radians(-5)) and arm.joints[3].speed == pytest.approx(math.radians(480))
    assert arm.tool().forward == pytest.approx(0.0597)


def test_fk_of_upright_rear_arm_and_level_forearm(arm):
    p, yaw = fk(arm, [0.0, 0.0, 0.0, 0.0])
    assert p == pytest.approx([0.147 + 0.0597, 0.0, arm.shoulder_height + 0.135 - arm.tool().down])
    p, yaw = fk(arm, [math.pi / 2, 0.0, 0.0, 0.25])
    assert p[:2] == pytest.approx([0.0, 0.147 + 0.0597], abs=1e-12) and yaw == pytest.approx(math.pi / 2 + 0.25)


def test_ik_round_trip(arm):
    for target, yaw in [((0.25, 0.05, 0.02), 0.3), ((0.2, -0.1, 0.08), -1.0), ((0.15, 0.15, 0.12), 2.0)]:
        q = ik(arm, target, yaw)
        p, y = fk(arm, q)
        assert np.abs(p - target).max() < 1e-9 and y == pytest.approx(yaw)


@pytest.mark.parametrize("target,word", [((0.5, 0.0, 0.0), "reaches"), ((0.1, 0.0, 0.0), "rear_arm"),
                                         ((-0.2, 0.0, 0.05), "base"), ((0.0, 0.0, 0.1), "base axis")])
def test_unreachable_targets_name_the_limit(arm, target, word):
    with pytest.raises(UnreachableError, match=word):
        ik(arm, target, 0.0)


def test_wrist_limit_and_symmetry(arm):
    with pytest.raises(UnreachableError, match="wrist"):
        ik(arm, (0.25, 0.0, 0.02), math.radians(170))
    q = ik(arm, (0.25, 0.0, 0.02), math.radians(170), yaw_period=math.pi)   # a brick looks the same turned 180 deg
    assert math.degrees(q[3]) == pytest.approx(-10.0)


def test_check_joints_rejects_nan_and_names_joint(arm):
    with pytest.raises(UnreachableError, match="forearm"):
        check_joints(arm, [0, 0.2, math.radians(95), 0])
    with pytest.raises(UnreachableError):
        check_joints(arm, [0, float("nan"), 0, 0])


def test_bad_config(tmp_path):
    p = tmp_path / "arm.yaml"
    p.write_text("rear_arm_mm: 135\n")
    with pytest.raises(ConfigError, match="missing key"):
        load_arm(p)
    with pytest.raises(ConfigError, match="not found"):
        load_arm(tmp_path / "none.yaml")


def test_cell_config_reads_and_sorts():
    from rapnet.arm.cell import load_cell

    cell = load_cell()
    assert cell.bin_for("bright_red/2x2").name == "small"
    assert cell.bin_for("lime/2x4").name == "large"
    assert cell.bin_for("tan/?").name == "reject"
    assert cell.tray_centre == pytest.approx([0.235, 0.0, 0.0])
