import dataclasses
import math

import numpy as np
import pytest

from rapnet.arm.cell import load_cell
from rapnet.arm.kinematics import check_joints, fk, joint_time
from rapnet.arm.planner import (DROP_CLEARANCE_M, PickTarget, PlannerConfig, drop_points, execute, format_plan,
                                from_target, load_planner_config, plan_picks)
from rapnet.errors import ConfigError, UnreachableError, ValueRangeError
from rapnet.perception.types import Detection, Status, Target
from rapnet.roi import Box


@pytest.fixture(scope="module")
def cell():
    return load_cell()


def _t(x, y, z, label="bright_red/2x4", cov=0.0, yaw=0.3, i=None, period=math.pi):
    return PickTarget(np.array([x, y, z]), yaw, label, yaw_period=period, coverage=cov, id=i)


def test_order_is_highest_then_least_covered(cell):
    ts = [_t(0.22, 0.0, 0.010, cov=0.0, i=1), _t(0.25, 0.05, 0.030, cov=0.4, i=2),
          _t(0.25, -0.05, 0.0315, cov=0.1, i=3), _t(0.2, 0.06, 0.010, cov=0.5, i=4)]
    plan = plan_picks(cell, ts)
    assert [p.target.id for p in plan.picks] == [3, 2, 1, 4]   # 30 and 31.5 mm share a 5 mm tier


def test_every_waypoint_is_checked_and_reaches_its_point(cell):
    plan = plan_picks(cell, [_t(0.24, 0.03, 0.02, label="lime/2x2", yaw=2.5, period=math.pi / 2),
                             _t(0.28, -0.06, 0.015, label="tan/1x4")])
    assert not plan.refused
    for pk in plan.picks:
        names = [w.name for w in pk.waypoints]
        assert names == ["over", "approach", "grasp", "lift", "up", "transfer", "place", "retreat"]
        for w in pk.waypoints:
            check_joints(cell.arm, w.q)
            assert np.abs(fk(cell.arm, w.q)[0] - w.position).max() < 1e-9
        assert pk.waypoints[2].position == pytest.approx(pk.target.centre - [0, 0, 0.004])   # press_mm
        assert pk.waypoints[1].action == "suction_on" and pk.waypoints[6].action == "suction_off"
        drop = pk.waypoints[6].position - pk.bin.centre
        assert drop[2] == pytest.approx(cell.place_height) and np.all(np.abs(drop[:2]) < pk.bin.inner / 2)
        assert pk.waypoints[0].position[2] == pytest.approx(cell.safe_height)
    assert [p.bin.name for p in plan.picks] == ["small", "long"]


def test_a_pick_with_one_unreachable_point_is_refused_whole(cell):
    near = _t(0.16, 0.0, 0.005, i=7)   # over and approach are reachable, the tray floor that close is not
    plan = plan_picks(cell, [near, _t(0.25, 0.0, 0.02, i=8)])
    assert [p.target.id for p in plan.picks] == [8]
    (t, why), = plan.refused
    assert t.id == 7 and "waypoint 'grasp'" in why and "forearm would need" in why
    with pytest.raises(UnreachableError, match=r"pick #7 bright_red/2x4: waypoint 'grasp'"):
        plan_picks(cell, [near], strict=True)


def test_cycle_time_from_joint_speeds(cell):
    t = [_t(0.25, 0.0, 0.02)]
    cfg = load_planner_config()
    plan = plan_picks(cell, t, config=cfg)
    w = plan.picks[0].waypoints
    assert w[0].time_s == pytest.approx(joint_time(cell.arm, cell.arm.home, w[0].q))
    assert w[5].time_s == pytest.approx(joint_time(cell.arm, w[4].q, w[5].q))
    # straight segments: at least the joint-space shortcut, suction dwell added
    assert w[1].time_s >= joint_time(cell.arm, w[0].q, w[1].q) + cfg.suction_dwell_s - 1e-12  # suction on
    assert w[2].time_s >= joint_time(cell.arm, w[1].q, w[2].q) - 1e-12
    slow = plan_picks(cell, t, config=dataclasses.replace(cfg, speed_ratio=0.5))
    dwell = 2 * cfg.suction_dwell_s
    assert slow.time_s - dwell == pytest.approx(2 * (plan.time_s - dwell))
    assert "cycle time" in format_plan(plan)
    with pytest.raises(ConfigError, match="speed_ratio"):
        PlannerConfig(speed_ratio=0.0)


def test_executor_runs_the_plan_on_a_driver(cell, recording_driver):
    plan = plan_picks(cell, [_t(0.25, 0.0, 0.02, i=1), _t(0.22, 0.05, 0.01, i=2)])
    d = recording_driver(cell.arm)
    with d:
        rep = execute(plan, d)
    assert rep.ok and rep.picked == ["#1 bright_red/2x4", "#2 bright_red/2x4"]
    assert len(d.sent) == 16 and d.suction == [True, False, True, False]
    planned = [w.q for p in plan.picks for w in p.waypoints]
    assert all(np.abs(q - p).max() < 1e-9 for (_, q), p in zip(d.sent, planned))
    assert [k for k, _ in d.sent[:3]] == ["joints", "linear", "linear"]


def test_executor_stops_the_arm_on_an_error(cell, recording_driver):
    plan = plan_picks(cell, [_t(0.25, 0.0, 0.02, i=1)])
    d = recording_driver(cell.arm)
    d.fail_at = 5
    with d:
        rep = execute(plan, d)
    assert not rep.ok and d.stopped and len(rep.done) == 5 and rep.picked == []
    assert "after 'up'" in rep.error and "ArmAlarm" in rep.error


def _target(size, located=True, visible=0.8):
    det = Detection(Box(10, 10, 20, 20), "bright_red", size)
    if not located:
        return Target(3, det, status=Status.OCCLUDED, reason="too little of the top face is visible")
    return Target(3, det, centre_base_m=np.array([0.25, 0.0, 0.02]), yaw_base_rad=0.4, top_height_m=0.02,
                  visible_fraction=visible)


def test_from_perception_target():
    p = from_target(_target("2x4"))
    assert p.yaw_period == pytest.approx(math.pi) and p.coverage == pytest.approx(0.2)
    assert p.label == "bright_red/2x4" and p.id == 3 and p.centre == pytest.approx([0.25, 0, 0.02])
    assert from_target(_target("2x2")).yaw_period == pytest.approx(math.pi / 2)
    with pytest.raises(ValueRangeError, match="top face"):
        from_target(_target("2x4", located=False))
    with pytest.raises(ValueRangeError, match="coverage"):
        PickTarget(np.zeros(3), 0.0, "x/1x2", coverage=1.5)


def test_a_grasp_below_the_tray_is_refused(cell):
    plan = plan_picks(cell, [_t(0.24, 0.03, 0.001, i=3)])
    (t, why), = plan.refused
    assert not plan.picks and "below the tray" in why


def test_plans_for_the_tool_it_is_given(cell):
    import dataclasses

    from rapnet.arm.kinematics import Tool

    arm = dataclasses.replace(cell.arm, tools={**cell.arm.tools, "long": Tool(0.0597, 0.09)})
    c2 = dataclasses.replace(cell, arm=arm)
    t = [_t(0.25, 0.0, 0.03)]
    a, b = plan_picks(c2, t), plan_picks(c2, t, tool="long")
    wa, wb = a.picks[0].waypoints[2], b.picks[0].waypoints[2]
    assert np.allclose(wa.position, wb.position) and not np.allclose(wa.q, wb.q)
    assert np.abs(fk(arm, wb.q, tool="long")[0] - wb.position).max() < 1e-9


@pytest.mark.parametrize("size, n", [("1x2", 9), ("2x2", 9), ("1x4", 6), ("2x4", 6), ("2x6", 3)])
def test_drop_points_spread_over_the_bin_floor_inside_its_walls(cell, size, n):
    b = cell.bin_for(f"red/{size}")
    points, yaw = drop_points(b, f"red/{size}")
    assert len(points) == n and yaw == 0.0   # the long side along base x (a square bin's first side)
    a, c = sorted(int(v) for v in size.split("x"))
    half = np.array([c, a]) * 0.008 / 2   # the footprint, long side along x
    offs = np.array([p - b.centre for p in points])
    assert np.all(offs[:, 2] == 0)
    assert np.all(np.abs(offs[:, :2]) + half <= b.inner / 2 - DROP_CLEARANCE_M + 1e-12)
    assert len({tuple(np.round(o, 6)) for o in offs}) == n
    if n > 1:   # the first two are the farthest apart, not neighbours
        gaps = np.linalg.norm(offs[:, None, :2] - offs[None, :, :2], axis=-1)
        assert gaps[0, 1] == pytest.approx(gaps.max())


def test_a_brick_of_no_known_size_is_dropped_over_the_bin_centre(cell):
    b = cell.bin_for("red/odd")
    points, _ = drop_points(b, "red/odd")
    assert len(points) == 1 and points[0] == pytest.approx(b.centre)


def test_successive_picks_into_one_bin_are_released_over_its_next_drop_points(cell):
    ts = [_t(0.24, 0.06 - 0.03 * k, 0.015, label="lime/2x2", yaw=0.4 + 0.3 * k, period=math.pi / 2, i=k)
          for k in range(4)]
    b = cell.bin_for("lime/2x2")
    points, _ = drop_points(b, "lime/2x2")
    for filled in ({}, {"small": 7}):
        plan = plan_picks(cell, ts, filled=filled)
        assert not plan.refused
        start = filled.get("small", 0)
        for k, pk in enumerate(plan.picks):
            place = next(w for w in pk.waypoints if w.name == "place")
            assert place.position == pytest.approx(points[(start + k) % len(points)] + [0, 0, cell.place_height])
            # the held brick turns with the tool: its long side lies along the bin's x axis at release
            assert math.cos(2 * place.yaw) == pytest.approx(1.0)
    other = plan_picks(cell, [_t(0.24, 0.0, 0.015, label="tan/1x4")], filled={"small": 3})
    assert next(w for w in other.picks[0].waypoints if w.name == "place").position == pytest.approx(
        drop_points(cell.bin_for("tan/1x4"), "tan/1x4")[0][0] + [0, 0, cell.place_height])   # another bin's count
