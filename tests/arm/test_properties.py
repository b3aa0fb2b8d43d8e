"""Property tests of the kinematics and of the limit guard every driver sits behind."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from rapnet.arm.kinematics import check_joints, fk, ik, load_arm, wrap_yaw
from rapnet.errors import UnreachableError

ARM = load_arm()
LO = np.array([j.lo for j in ARM.joints])
HI = np.array([j.hi for j in ARM.joints])
SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def joint_vectors(margin=0.0):
    return st.tuples(*[st.floats(float(lo - margin), float(hi + margin), allow_nan=False) for lo, hi in zip(LO, HI)])


@SETTINGS
@given(q=joint_vectors())
def test_fk_ik_fk_round_trip_over_the_whole_joint_space(q):
    p, yaw = fk(ARM, q)
    q2 = ik(ARM, p, yaw)                     # every in-limit pose must be found again
    check_joints(ARM, q2)
    p2, yaw2 = fk(ARM, q2)
    assert np.abs(p2 - p).max() < 1e-5       # 0.01 mm
    assert abs(wrap_yaw(yaw2 - yaw)) < 1e-9


def _rz_distance(q12, a_target, z_target, tool):
    rear, fore = q12
    r = ARM.rear_arm * math.sin(rear) + ARM.forearm * math.cos(fore) + tool.forward
    z = ARM.shoulder_height + ARM.rear_arm * math.cos(rear) - ARM.forearm * math.sin(fore) - tool.down
    return math.hypot(r - a_target, z - z_target)


_G1, _G2 = np.meshgrid(np.linspace(LO[1], HI[1], 60), np.linspace(LO[2], HI[2], 60), indexing="ij")
_GRID_Q = np.stack([_G1.ravel(), _G2.ravel()], 1)
_GRID_R = ARM.rear_arm * np.sin(_G1) + ARM.forearm * np.cos(_G2) + ARM.tool().forward
_GRID_Z = ARM.shoulder_height + ARM.rear_arm * np.cos(_G1) - ARM.forearm * np.sin(_G2) - ARM.tool().down


def nearest_in_limits(p):
    """Independent of ik: the smallest distance (m) from the target's r-z point to any
    in-limit (rear arm, forearm) pose, by a grid search polished with bounded L-BFGS-B."""
    tool = ARM.tool()
    rho, z = math.hypot(p[0], p[1]), p[2]
    dist = np.hypot(_GRID_R - rho, _GRID_Z - z)
    seeds = [(float(dist.flat[i]), _GRID_Q[i]) for i in np.argsort(dist, axis=None)[:3]]
    best = seeds[0][0]
    for _, x0 in seeds:
        res = minimize(_rz_distance, x0, args=(rho, z, tool), method="L-BFGS-B",
                       bounds=[(LO[1], HI[1]), (LO[2], HI[2])], options={"ftol": 1e-15, "gtol": 1e-12})
        best = min(best, float(res.fun))
    return best


def has_solution(p, yaw):
    base = math.atan2(p[1], p[0])
    if not LO[0] <= base <= HI[0] or math.hypot(p[0], p[1]) < 1e-9:
        return False
    w0 = wrap_yaw(yaw - base)
    if not any(LO[3] <= w0 + k * 2 * math.pi <= HI[3] for k in (-1, 0, 1)):
        return False
    return nearest_in_limits(p) < 1e-7


targets = st.tuples(st.floats(-0.4, 0.4), st.floats(-0.4, 0.4), st.floats(-0.2, 0.35))


@settings(max_examples=80, deadline=None)
@given(p=targets, yaw=st.floats(-math.pi, math.pi))
def test_ik_accepts_exactly_the_reachable_targets(p, yaw):
    p = np.array(p)
    try:
        q = ik(ARM, p, yaw)
    except UnreachableError:
        assert not has_solution(p, yaw), "ik refused a target that has an in-limit solution"
        return
    check_joints(ARM, q)
    p2, yaw2 = fk(ARM, q)
    assert np.abs(p2 - p).max() < 1e-9 and abs(wrap_yaw(yaw2 - yaw)) < 1e-9


@settings(max_examples=60, deadline=None)
@given(q=joint_vectors(margin=math.radians(10)))
def test_poses_just_outside_the_limits_are_refused_or_reached_another_way(q):
    """FK of joints up to 10 deg past a limit: IK either finds an in-limit pose for that
    point (the other elbow) or refuses it, and then truly none exists."""
    p, yaw = fk(ARM, q)
    try:
        q2 = ik(ARM, p, yaw)
    except UnreachableError:
        assert not has_solution(p, yaw)
        return
    check_joints(ARM, q2)
    assert np.abs(fk(ARM, q2)[0] - p).max() < 1e-9


command = st.one_of(
    st.tuples(st.just("joints"), joint_vectors(margin=math.radians(40))),
    st.tuples(st.just("to"), targets, st.floats(-4, 4), st.booleans()),
    st.tuples(st.just("joints_nan"), st.integers(0, 3)),
)


@settings(max_examples=120, deadline=None)
@given(cmds=st.lists(command, min_size=1, max_size=12))
def test_no_command_outside_the_limits_ever_reaches_a_driver(recording_driver, cmds):
    d = recording_driver(ARM)
    with d:
        accepted = 0
        for c in cmds:
            n = len(d.sent)
            try:
                if c[0] == "joints":
                    d.move_joints(c[1])
                elif c[0] == "joints_nan":
                    q = list(ARM.home)
                    q[c[1]] = float("nan")
                    d.move_joints(q)
                else:
                    d.move_to(c[1], c[2], linear=c[3])
                accepted += 1
                assert len(d.sent) == n + 1
            except UnreachableError:
                assert len(d.sent) == n, "a refused command still reached the driver"
        assert len(d.sent) == accepted
        for _, q in d.sent:
            check_joints(ARM, q)
            assert np.all(q >= LO - 1e-9) and np.all(q <= HI + 1e-9)


def test_a_disconnected_driver_sends_nothing(recording_driver):
    from rapnet.errors import NotConnectedError

    d = recording_driver(ARM)
    with pytest.raises(NotConnectedError, match="connect"):
        d.move_joints(ARM.home)
    assert d.sent == []
