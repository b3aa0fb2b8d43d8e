"""The sim driver: scripted picks by true pose, suction and gripper readback, alarms, limits."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import math

import numpy as np
import pytest

from rapnet.arm.driver import ArmAlarm, make_driver
from rapnet.arm.kinematics import fk, ik, joint_time, load_arm
from rapnet.arm.sim import SimDriver
from rapnet.errors import ConfigError, NotConnectedError, UnreachableError
from rapnet.render.rig import RenderRig
from rapnet.sim import HandoverPath, SimCell

SMALL = RenderRig(160, 120, 80.0 / math.tan(math.radians(35.0)), 0.06)


@pytest.fixture
def sim():
    with SimCell(seed=4, bricks=4, rig=SMALL) as s:
        yield s


@pytest.fixture
def drv(sim):
    d = make_driver("sim", sim.cell.arm, cell=sim)
    d.connect()
    yield d
    d.disconnect()


def _flat_brick(sim):
    """A brick with a face up (studs up or lying on a side), as a suction cup needs."""
    flat = [o for o in sim.truth() if np.abs(o.T_base_obj[2, :3]).max() > 0.98]
    assert flat, "no brick of the test cell shows a horizontal face"
    return min(flat, key=lambda o: o.top[2])


def _free_floor_point(sim, clearance=0.035):
    """A tray floor point at least ``clearance`` from every brick (base frame)."""
    c, objs = sim.cell, sim.truth()
    for fx in np.linspace(-0.4, 0.4, 9):
        for fy in np.linspace(-0.4, 0.4, 9):
            p = c.tray_centre[:2] + [fx * c.tray_inner[0], fy * c.tray_inner[1]]
            if all(np.linalg.norm(o.position[:2] - p) > clearance for o in objs):
                return np.array([*p, 0.006])
    pytest.skip("no free floor point in this tray")


def test_scripted_pick_drops_the_brick_into_its_bin(sim, drv):
    c = sim.cell
    o = _flat_brick(sim)
    target = c.bin_for(o.label)
    drv.move_to([*o.top[:2], c.safe_height], o.yaw, yaw_period=math.pi)
    drv.move_to(o.top + [0, 0, c.approach], o.yaw, yaw_period=math.pi)
    drv.move_to(o.top, o.yaw, linear=True, yaw_period=math.pi)
    drv.set_suction(True)
    assert drv.holding() == o.id and drv.vacuum()
    drv.move_to([*o.top[:2], c.safe_height], o.yaw, linear=True, yaw_period=math.pi)
    lifted = next(x for x in sim.truth() if x.id == o.id)
    assert lifted.region == "held" and lifted.position[2] > c.safe_height - 0.02   # it came up with the cup
    drv.move_to([*target.centre[:2], c.place_height])
    drv.set_suction(False)
    assert drv.holding() is None
    drv.advance(1.0)
    placed = next(x for x in sim.truth() if x.id == o.id)
    assert placed.region == target.name and placed.position[2] < 0.03       # it fell into the bin
    others = [x for x in sim.truth() if x.id != o.id]
    assert all(x.region == "tray" for x in others)


def test_suction_over_nothing_holds_nothing(sim, drv):
    p = _free_floor_point(sim)
    drv.move_to(p + [0, 0, 0.002], 0.0)
    drv.set_suction(True)
    assert drv.holding() is None and not drv.vacuum()
    drv.move_to(p + [0, 0, 0.08], 0.0, linear=True)
    assert drv.holding() is None
    assert all(o.region == "tray" for o in sim.truth())


def test_suction_on_grabs_the_brick_the_cup_comes_down_on(sim, drv):
    o = _flat_brick(sim)
    drv.move_to(o.top + [0, 0, 0.03], o.yaw, yaw_period=math.pi)
    drv.set_suction(True)
    assert drv.holding() is None   # 3 cm above: nothing yet
    drv.move_to(o.top, o.yaw, linear=True, yaw_period=math.pi)
    assert drv.holding() == o.id


def test_moves_take_the_joint_time_and_linear_moves_stay_straight(sim, drv):
    arm = sim.cell.arm
    q0 = drv.joints()
    p0, p1 = np.array([0.20, -0.06, 0.05]), np.array([0.27, 0.06, 0.05])
    t0 = drv.sim_time
    q1 = drv.move_to(p0, 0.0)
    assert drv.sim_time - t0 == pytest.approx(joint_time(arm, q0, q1), abs=2 * sim.timestep)
    drv.move_to(p1, 0.0, linear=True, wait=False)
    worst = 0.0
    while drv.busy:
        drv.advance(0.02)
        p, _ = drv.pose()
        s = np.clip(np.dot(p - p0, p1 - p0) / np.dot(p1 - p0, p1 - p0), 0, 1)
        worst = max(worst, float(np.linalg.norm(p - (p0 + s * (p1 - p0)))))
    assert np.allclose(drv.pose()[0], p1, atol=1e-9) and worst < 1e-3


def test_emergency_stop_freezes_the_arm(sim, drv):
    drv.move_to([0.25, 0.1, 0.08], 0.0, wait=False)
    drv.advance(0.05)
    assert drv.busy
    drv.emergency_stop()
    frozen = drv.joints()
    drv.advance(0.5)
    assert np.array_equal(drv.joints(), frozen) and not drv.busy
    assert any("emergency stop" in a for a in drv.alarms())
    with pytest.raises(ArmAlarm, match="clear_alarms"):
        drv.move_joints(sim.cell.view_pose)
    drv.clear_alarms()
    assert np.allclose(drv.move_joints(sim.cell.view_pose), drv.joints())


def test_cup_into_the_tray_floor_is_a_collision(sim, drv):
    p = _free_floor_point(sim)
    drv.move_to(p + [0, 0, 0.03], 0.0)
    with pytest.raises(ArmAlarm, match="collision: the tool hit tray"):
        drv.move_to(p - [0, 0, 0.01], 0.0, linear=True)
    stopped, _ = drv.pose()
    assert stopped[2] > p[2] - 0.01 + 0.005   # it stopped on the way down
    assert drv.alarms() and not drv.busy
    with pytest.raises(ArmAlarm):
        drv.move_to(p + [0, 0, 0.03], 0.0)
    drv.clear_alarms()
    drv.move_to(p + [0, 0, 0.03], 0.0, linear=True)   # back out of the contact it started in


def test_out_of_limit_commands_never_reach_the_sim(sim, drv, monkeypatch):
    sent = []
    monkeypatch.setattr(SimDriver, "_move_joints", lambda self, q, wait: sent.append(q))
    t0, q0 = drv.sim_time, drv.joints()
    with pytest.raises(UnreachableError, match="base"):
        drv.move_joints([math.radians(130), 0.2, 0.2, 0.0])
    with pytest.raises(UnreachableError):
        drv.move_to([0.45, 0.0, 0.02], 0.0)
    assert sent == [] and drv.sim_time == t0 and np.array_equal(drv.joints(), q0)


def test_driver_checks_connection_and_cell(sim):
    d = make_driver("sim", sim.cell.arm, cell=sim)
    with pytest.raises(NotConnectedError):
        d.move_joints(sim.cell.view_pose)
    other = load_arm()
    other = type(other)(**{**other.__dict__, "forearm": other.forearm + 0.01})
    with pytest.raises(ConfigError, match="differs"):
        make_driver("sim", other, cell=sim)
    with pytest.raises(ConfigError, match="either"):
        make_driver("sim", sim.cell.arm, cell=sim, seed=3)
    with pytest.raises(ConfigError, match="unknown arm driver"):
        make_driver("nosuch", sim.cell.arm)


def test_gripper_takes_the_handover_brick_off_its_path():
    h = HandoverPath()
    with SimCell(seed=2, bricks=2, rig=SMALL, tool="gripper", handover=h) as s:
        d = make_driver("sim", s.cell.arm, cell=s, tool="gripper")
        d.connect()
        d.set_gripper(True)
        assert d.holding() is None   # the brick is far from the open hand at the view pose
        d.set_gripper(False)
        t_arrive = s.sim_time
        for _ in range(4):   # aim where the brick will be when the arm gets there
            p, yaw = h.pose(t_arrive)
            q = ik(s.cell.arm, p, yaw, tool="gripper", yaw_period=math.pi)
            t_arrive = s.sim_time + joint_time(s.cell.arm, d.joints(), q)
        d.move_joints(q)
        assert np.linalg.norm(fk(s.cell.arm, d.joints(), "gripper")[0] - h.pose(s.sim_time)[0]) < 0.005
        d.set_gripper(True)
        assert d.holding() == s.handover_id
        d.move_to([*s.cell.tray_centre[:2], 0.06], 0.0)
        held = next(o for o in s.truth() if o.id == s.handover_id)
        assert held.region == "held"
        d.set_gripper(False)
        d.advance(1.0)
        assert next(o for o in s.truth() if o.id == s.handover_id).region == "tray"   # it fell off the path
