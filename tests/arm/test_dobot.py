"""The Dobot driver against the byte-level emulator: normal use and every fault."""

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rapnet.arm import dobot_protocol as P
from rapnet.arm.dobot import DobotDriver, DobotTimeout
from rapnet.arm.dobot_emulator import DobotEmulator
from rapnet.arm.driver import ArmAlarm, make_driver
from rapnet.arm.kinematics import fk, load_arm
from rapnet.errors import NotConnectedError

ARM = load_arm()
FAST = dict(timeout=0.2, move_margin=0.3, poll=0.005)


@pytest.fixture
def emu():
    e = DobotEmulator(ARM, time_scale=0.02)
    yield e
    e.close()


@pytest.fixture
def dobot(emu):
    d = make_driver("dobot", ARM, port=emu.port, **FAST)
    d.connect()
    yield d
    d.disconnect()
    assert emu.errors == [], "the driver sent frames the arm would not accept"


def _stopped(emu, suction_off=True, stops=2):
    """The emulated arm was force-stopped (once on connect, once more by the fault),
    its queue cleared and, where it matters, its suction off. The driver's stop frames
    may still be in flight: wait up to 0.5 s for them."""
    deadline = time.monotonic() + 0.5
    while time.monotonic() < deadline:
        with emu._lock:
            ok = emu.force_stops >= stops and not emu.running and len(emu.queue) == 0 and (
                not suction_off or emu.suction[1] == 0)
        if ok:
            return
        time.sleep(0.005)
    raise AssertionError(f"arm not stopped: force_stops {emu.force_stops}, running {emu.running}, "
                         f"queue {len(emu.queue)}, suction {emu.suction}")


# -- protocol ---------------------------------------------------------------------------
def test_frame_bytes_match_the_protocol():
    assert P.encode(10, 0) == bytes.fromhex("aa aa 02 0a 00 f6")            # GetPose
    f = P.encode(62, 3, bytes([1, 1]))                                         # queued suction on
    assert f == bytes.fromhex("aa aa 04 3e 03 01 01") + bytes([(-(62 + 3 + 2)) & 0xFF])


frames = st.lists(st.tuples(st.integers(0, 255), st.integers(0, 3), st.binary(max_size=40)), max_size=6)


@settings(max_examples=60, deadline=None)
@given(fs=frames, junk=st.binary(max_size=8), cuts=st.lists(st.integers(1, 30), max_size=8))
def test_parser_recovers_every_frame_from_any_chunking(fs, junk, cuts):
    data = junk.replace(b"\xaa", b"\x55") + b"".join(P.encode(*f) for f in fs)
    parser, got, k = P.FrameParser(), [], 0
    for c in cuts + [len(data)]:
        got += parser.feed(data[k:k + c])
        k += c
    assert [(g.id, g.ctrl, g.params) for g in got] == [(i, c, bytes(p)) for i, c, p in fs]
    assert bool(parser.errors) == bool(junk)


def test_parser_drops_bad_checksums_and_resyncs():
    good = P.encode(246, 0, (7).to_bytes(8, "little"))
    bad = bytearray(P.encode(10, 0, bytes(32)))
    bad[-1] ^= 0xFF
    parser = P.FrameParser()
    got = parser.feed(bytes(bad) + b"\x01\x02" + good)
    assert [g.id for g in got] == [246] and any("checksum" in e for e in parser.errors)


# -- normal use -------------------------------------------------------------------------------
def test_connect_stops_clears_then_starts_the_queue(emu, dobot):
    ids = emu.sent_ids()
    assert ids.index(242) < ids.index(245) < ids.index(240)
    assert emu.running and dobot.connected
    assert emu.params["ptp_joint_params"][0] == pytest.approx(320 * 0.5)
    assert emu.params["end_effector_params"][0] == pytest.approx(59.7, abs=1e-4)


def test_move_pose_and_modes(emu, dobot):
    q = dobot.move_to([0.25, 0.05, 0.02], 0.3)
    assert emu.joints == pytest.approx(np.degrees(q), abs=1e-4)
    assert [f.params[0] for f in emu.received if f.id == 84] == [4]             # MOVJ by angles
    p, yaw = dobot.pose()
    assert p == pytest.approx([0.25, 0.05, 0.02], abs=1e-6) and yaw == pytest.approx(0.3, abs=1e-6)
    dobot.move_to([0.25, 0.05, 0.06], 0.3, linear=True)
    assert [f.params[0] for f in emu.received if f.id == 84][-1] == 5           # MOVL by angles
    xyz, j = dobot.dobot_pose()
    assert xyz[2] == pytest.approx((0.06 - ARM.shoulder_height + ARM.tool().down) * 1000, abs=1e-3)


def test_home_homing_and_suction(emu, dobot):
    dobot.move_joints([0.5, 0.3, 0.2, 0.1])
    dobot.home()
    assert emu.joints == pytest.approx(np.degrees(ARM.home), abs=1e-4)
    dobot.homing(timeout=1.0)
    assert emu.joints == pytest.approx([0, 0, 0, 0], abs=1e-4)
    dobot.set_suction(True)
    assert emu.suction == (1, 1)
    dobot.set_suction(False)
    assert emu.suction == (1, 0)


def test_alarms_are_read_and_cleared(emu, dobot):
    assert dobot.alarms() == []
    emu.raise_alarm(0x40)
    emu.raise_alarm(0x12)
    assert dobot.alarms() == ["0x12 plan: inverse kinematics limit", "0x40 limit J1 positive"]
    dobot.clear_alarms()
    assert emu.alarms == set() and emu.received[-1].id == 20 and emu.received[-1].rw


def test_emergency_stop_mid_move(emu, dobot):
    emu.time_scale = 1.0
    dobot.set_suction(True)
    dobot.move_joints([1.5, 0.3, 0.2, 0.1], wait=False)
    time.sleep(0.05)
    dobot.emergency_stop()
    _stopped(emu)
    assert 0 < emu.joints[0] < 80                      # stopped part of the way


def test_disconnect_then_nothing_is_sent(emu, dobot):
    dobot.disconnect()
    n = len(emu.received)
    with pytest.raises(NotConnectedError, match="connect"):
        dobot.move_joints(ARM.home)
    assert len(emu.received) == n and not dobot.connected


# -- faults ---------------------------------------------------------------------------------
def test_target_outside_the_arms_own_limits_raises_an_alarm_and_stops():
    with DobotEmulator(ARM, time_scale=0.02, limits_deg=[[-90, 90], [-5, 90], [-15, 90], [-140, 140]]) as emu:
        with DobotDriver(ARM, port=emu.port, **FAST) as d:
            d.set_suction(True)
            with pytest.raises(ArmAlarm, match="limit J1 positive"):
                d.move_joints([math.radians(100), 0.3, 0.3, 0.0])      # fine for our model, not for this arm
            _stopped(emu)
            assert d.connected and emu.joints[0] < 1                   # it never moved there
            d.clear_alarms()
        assert emu.errors == []


def test_refused_move_is_an_alarm_not_a_hang(emu, dobot):
    emu.refuse_next_move(0x12)
    t = time.monotonic()
    with pytest.raises(ArmAlarm, match="inverse kinematics limit"):
        dobot.move_joints([0.2, 0.3, 0.3, 0.0])
    assert time.monotonic() - t < 1.0
    _stopped(emu)


def test_after_an_alarm_the_arm_can_go_on(emu, dobot):
    emu.refuse_next_move(0x12)
    with pytest.raises(ArmAlarm):
        dobot.move_joints([0.2, 0.3, 0.3, 0.0])
    with pytest.raises(ArmAlarm, match="clear_alarms"):
        dobot.move_joints([0.2, 0.3, 0.3, 0.0])           # stopped stays stopped until told
    dobot.clear_alarms()
    dobot.move_joints([0.2, 0.3, 0.3, 0.0])
    assert emu.joints[0] == pytest.approx(math.degrees(0.2), abs=1e-4) and emu.running


def test_an_arm_that_stops_answering_times_out_and_is_stopped(emu, dobot):
    dobot.set_suction(True)
    emu.mute = True
    t = time.monotonic()
    with pytest.raises(DobotTimeout, match="no valid reply.*nothing came back"):
        dobot.move_joints([0.2, 0.3, 0.3, 0.0])
    assert time.monotonic() - t < 1.0
    _stopped(emu)                                       # it still obeyed the stop
    assert not dobot.connected
    with pytest.raises(NotConnectedError):
        dobot.joints()


def test_a_port_that_vanishes_mid_command(emu, dobot):
    emu.time_scale = 1.0
    emu.vanish_on(246)                                  # while the driver waits on the queue index
    with pytest.raises(NotConnectedError, match="lost the Dobot"):
        dobot.move_joints([1.0, 0.3, 0.3, 0.0])
    assert not dobot.connected and emu.vanished and emu._motion is None


def test_one_garbled_reply_is_read_again(emu, dobot):
    for kind in ("short", "checksum", "noise"):
        emu.garble(1, kind)
        assert dobot.joints() == pytest.approx(ARM.home, abs=1e-6)
    assert dobot.connected


def test_garbled_replies_to_a_command_give_up_and_stop(emu, dobot):
    dobot.set_suction(True)
    emu.garble(1, "checksum")
    with pytest.raises(DobotTimeout, match="bad checksum"):
        dobot.move_joints([0.2, 0.3, 0.3, 0.0])
    _stopped(emu)
    assert not dobot.connected


def test_short_replies_give_up_and_stop(emu, dobot):
    dobot.set_suction(True)
    emu.garble(4, "short")
    with pytest.raises(DobotTimeout, match="unfinished frame"):
        dobot.joints()
    _stopped(emu)


def test_a_move_that_never_finishes_times_out_and_stops(emu, dobot):
    emu.time_scale = 100.0
    with pytest.raises(ArmAlarm, match="did not finish"):
        dobot.move_joints([0.4, 0.3, 0.3, 0.0])
    _stopped(emu)


def test_connect_failures(emu):
    with pytest.raises(NotConnectedError, match="cannot open"):
        DobotDriver(ARM, port="/dev/nonexistent-dobot", **FAST).connect()
    emu.mute = True
    d = DobotDriver(ARM, port=emu.port, **FAST)
    with pytest.raises(DobotTimeout):
        d.connect()
    assert not d.connected


# -- end to end: a pick plan on the emulated arm -------------------------------------------------
def _plan(cell):
    from rapnet.arm.planner import PickTarget, plan_picks

    return plan_picks(cell, [PickTarget(np.array([0.25, 0.0, 0.02]), 0.3, "bright_red/2x4", id=1),
                             PickTarget(np.array([0.22, 0.06, 0.01]), -0.4, "lime/2x2", id=2)])


def test_a_pick_plan_runs_on_the_emulated_arm(emu, dobot):
    from rapnet.arm.cell import load_cell
    from rapnet.arm.planner import execute

    cell = load_cell()
    plan = _plan(cell)
    suction_log = []
    real = dobot._set_suction
    dobot._set_suction = lambda on: (real(on), suction_log.append(emu.suction[1]))[0]
    rep = execute(plan, dobot)
    assert rep.ok and rep.picked == ["#1 bright_red/2x4", "#2 lime/2x2"]
    assert suction_log == [1, 0, 1, 0]
    last = plan.picks[-1].waypoints[-1]
    assert emu.joints == pytest.approx(np.degrees(last.q), abs=1e-3)
    p, _ = fk(ARM, np.radians(emu.joints))
    assert np.abs(p - last.position).max() < 1e-5      # the arm ends over the bin, within 0.01 mm
    modes = [f.params[0] for f in emu.received if f.id == 84]
    assert modes == [4, 5, 5, 5, 5, 4, 5, 5] * 2      # joint moves MOVJ, straight segments MOVL


def test_an_alarm_mid_plan_stops_the_arm_with_suction_off():
    from rapnet.arm.cell import load_cell
    from rapnet.arm.planner import execute

    cell = load_cell()
    plan = _plan(cell)
    # this arm's base stops at 100 deg: the 'large' bin (110.6 deg) is beyond it
    with DobotEmulator(ARM, time_scale=0.02, limits_deg=[[-100, 100], [-5, 90], [-15, 90], [-140, 140]]) as emu:
        with DobotDriver(ARM, port=emu.port, **FAST) as d:
            rep = execute(plan, d)
            assert not rep.ok and "limit J1 positive" in rep.error and "after 'up'" in rep.error
            assert rep.picked == [] and [w for _, w, _ in rep.done][-1] == "up"
            _stopped(emu)                                  # force stop, queue cleared, suction off
        assert emu.errors == []


def test_the_pick_loop_recovers_from_an_alarm_on_the_dobot(emu, dobot):
    """An alarm mid-pick: the loop clears it (before suction off, which an alarmed arm
    refuses), rises, looks again and picks on."""
    import dataclasses

    from rapnet.arm.cell import load_cell
    from rapnet.perception.pipeline import LocateResult
    from rapnet.perception.types import Detection, Status, Target
    from rapnet.pipeline import PickLoop, PickLoopConfig
    from rapnet.roi import Box
    from rapnet.types import StereoCalibration, StereoPair

    cell = dataclasses.replace(load_cell(), T_base_cam=np.eye(4))
    calib = StereoCalibration.ideal(32, 24, 60.0, 0.06)

    class Camera:
        def capture(self):
            img = np.zeros((24, 32, 3), np.uint8)
            return StereoPair(img, img, rectified=True, calibration=calib)

    class Locator:
        T_base_cam, calls = None, 0

        def locate(self, left, right):
            self.calls += 1
            if self.calls == 1:
                emu.refuse_next_move()     # the pick's first motion will raise an alarm
            if self.calls > 2:
                return LocateResult([])
            t = Target(1, Detection(Box(0, 0, 4, 4), "bright_red", "2x4"), Status.OK,
                       centre_base_m=np.array([0.25, 0.0, 0.02]), yaw_base_rad=0.3, top_height_m=0.02)
            return LocateResult([t])

    loop = PickLoop(cell, Camera(), Locator(), dobot, PickLoopConfig(annotate=False, avoid_radius=0.0))
    res = loop.run()
    assert [p.result for p in res.picks] == ["alarm", "placed"], [p.reason for p in res.picks]
    assert res.stop_reason == "no brick left to pick" and dobot.alarms() == []
    assert emu.suction[1] == 0


def test_a_wait_covers_the_moves_queued_without_waiting():
    """Two long moves queued with wait=False, then suction on: its wait must cover both
    moves (their real duration here), not time out and stop the arm."""
    with DobotEmulator(ARM, time_scale=1.0) as emu:
        with DobotDriver(ARM, port=emu.port, **FAST) as d:
            d.move_joints(np.radians([100, 30, 30, 0]), wait=False)   # 100 deg of base, ~0.3 s each
            d.move_joints(np.radians([-100, 30, 30, 0]), wait=False)  # 200 deg, ~0.6 s
            d.move_joints(np.radians([100, 30, 30, 0]), wait=False)
            d.set_suction(True)
            assert emu.suction[1] == 1 and d.alarms() == []
        assert emu.errors == []
