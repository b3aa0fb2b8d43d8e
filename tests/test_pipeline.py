"""The pick loop on the simulated cell.

Most tests drive the loop with a locator built in this file from the simulator's true
poses: they check the loop's own logic (plan, grasp, vacuum check, place, look again,
scoring). The slow end-to-end test perceives through the rendered cameras.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import dataclasses
import math

import numpy as np
import pytest

from rapnet.arm.cell import Bin, load_cell
from rapnet.arm.driver import make_driver
from rapnet.errors import ConfigError
from rapnet.perception.pipeline import LocateResult
from rapnet.perception.types import Detection, Status, Target
from rapnet.pipeline import PickLoop, PickLoopConfig, SimScorer, T_base_cam_for
from rapnet.render.rig import RenderRig
from rapnet.roi import Box
from rapnet.sim import SimCell

SMALL = RenderRig(160, 120, 80.0 / math.tan(math.radians(35.0)), 0.06)


class TruthLocator:
    """Targets from the simulator's truth (test double of BrickLocator), optionally shifted."""

    def __init__(self, sim, shift=(0.0, 0.0, 0.0)):
        self.sim, self.shift, self.T_base_cam, self.calls = sim, np.asarray(shift), None, 0

    def locate(self, left, right):
        self.calls += 1
        out = []
        for k, o in enumerate(o for o in self.sim.truth() if o.label and o.region == "tray"):
            colour, size = o.label.split("/")
            det = Detection(Box(0, 0, 4, 4), colour, size)
            out.append(Target(k + 1, det, Status.OK, centre_base_m=np.asarray(o.top) + self.shift,
                              yaw_base_rad=o.yaw, top_height_m=float(o.top[2]), centre_cam_m=np.zeros(3),
                              yaw_cam_rad=0.0, extra={"true_id": o.id}))
        return LocateResult(out)


@pytest.fixture
def sim():
    with SimCell(seed=4, bricks=4, rig=SMALL) as s:
        yield s


def _loop(sim, locator, **kw):
    drv = make_driver("sim", sim.cell.arm, cell=sim)
    drv.connect()
    drv.home()
    return PickLoop(sim.cell, sim, locator, drv, PickLoopConfig(**kw), scorer=SimScorer(sim, sim.cell)), drv


def test_loop_sorts_every_brick_it_is_shown(sim):
    loc = TruthLocator(sim)
    loop, drv = _loop(sim, loc)
    res = loop.run()
    assert res.score["bricks"] == 4
    assert res.score["sorted_fraction"] == 1.0, [(p.label, p.result, p.outcome) for p in res.picks]
    assert [p.outcome for p in res.picks] == ["sorted"] * 4
    assert all(p.position_error_m < 1e-6 for p in res.picks)
    assert res.stop_reason == "no brick left to pick" and loc.calls == 6    # one look per pick, two to see it empty
    assert all(p.cycle_s > 0 for p in res.picks) and len(res.frames) == 6
    regions = {o.region for o in sim.truth() if o.label}
    assert "tray" not in regions and drv.holding() is None


def test_bricks_released_into_one_bin_spread_over_its_floor_and_stay_in_it():
    # one 70 mm bin takes every class: eight bricks released over one point stack into a
    # tower that topples over the wall
    from rapnet.sim.world import default_sim_cell_path

    cell = load_cell(default_sim_cell_path())
    one = dataclasses.replace(cell, bins=(Bin("all", np.array([0.0, 0.215, 0.0]), np.array([0.07, 0.07]), ("*",)),))
    with SimCell(one, seed=114, bricks=8, rig=SMALL) as s:
        loop, _ = _loop(s, TruthLocator(s))
        res = loop.run()
        assert res.score["bricks"] == 8 and res.score["outcomes"] == {"sorted": 8}, res.score
        tops = np.array([o.top for o in s.truth() if o.label])
    assert tops[:, 2].max() < 0.04   # no pile higher than four bricks


class TrayLocator(TruthLocator):
    """The truth, with a tray region over part of the frame (as a located floor carries)."""

    def locate(self, left, right):
        from rapnet.perception.geometry import Floor

        res = super().locate(left, right)
        region = np.zeros(left.shape[:2], bool)
        region[30:90, 40:120] = True
        res.floor = Floor((np.array([0.0, 0.0, -1.0]), 0.4), region, np.zeros(left.shape[:2], np.float32), True)
        return res


def test_the_annotated_frames_show_the_tray_enlarged(sim):
    loop, _ = _loop(sim, TrayLocator(sim))
    res = loop.run()
    # the region (80 x 60 px) and 8 px around it, three times as large (640 columns at most 3x)
    assert res.frames and all(f.shape == (3 * 76, 3 * 96, 3) for f in res.frames)
    loop, _ = _loop(sim, TruthLocator(sim))   # no tray found: the whole frame
    res = loop.run()
    assert all(f.shape == (SMALL.height, SMALL.width, 3) for f in res.frames)


class BlinkingLocator(TruthLocator):
    """The truth, except that the ``blink``-th frame finds nothing (a detection that misses a brick)."""

    def __init__(self, sim, blink):
        super().__init__(sim)
        self.blink = blink

    def locate(self, left, right):
        res = super().locate(left, right)
        return LocateResult([]) if self.calls == self.blink else res


@pytest.mark.parametrize("empty_looks, sorted_", [(1, 3), (2, 4)])
def test_an_empty_frame_is_looked_at_again_before_the_loop_stops(sim, empty_looks, sorted_):
    loop, _ = _loop(sim, BlinkingLocator(sim, blink=4), empty_looks=empty_looks)  # the 4th frame misses the last brick
    res = loop.run()
    assert res.score["sorted"] == sorted_ and res.stop_reason == "no brick left to pick"


def test_empty_looks_below_one_is_refused():
    with pytest.raises(ConfigError, match="empty_looks"):
        PickLoopConfig(empty_looks=0)


def test_missed_grasps_are_reported_and_stop_the_loop(sim):
    loop, _ = _loop(sim, TruthLocator(sim, shift=(0.0, 0.0, 0.03)), max_failures=2)  # always 3 cm too high
    res = loop.run()
    assert [p.result for p in res.picks] == ["missed", "missed"]
    assert res.stop_reason == "2 failed picks in a row"
    assert res.score["sorted"] == 0 and res.score["outcomes"] == {"in_tray": 4}
    assert all(p.position_error_m == pytest.approx(0.03, abs=1e-6) for p in res.picks)


def test_camera_mounts(tmp_path):
    cell = load_cell()
    with pytest.raises(ConfigError, match="T_base_cam"):
        T_base_cam_for(cell, cell.view_pose)
    import dataclasses

    T_tool_cam = np.eye(4)
    T_tool_cam[:3, 3] = [0.0, 0.0, 0.05]
    on_arm = dataclasses.replace(cell, camera_mount="on_arm", T_tool_cam=T_tool_cam)
    from rapnet.arm.kinematics import fk

    p, yaw = fk(cell.arm, cell.view_pose)
    T = T_base_cam_for(on_arm, cell.view_pose)
    assert T[:3, 3] == pytest.approx(p + [0, 0, 0.05])
    assert T[:2, 0] == pytest.approx([math.cos(yaw), math.sin(yaw)])


@pytest.mark.slow
def test_handover_takes_a_held_brick_by_what_the_cameras_see():
    from rapnet.pipeline import run_handover
    from rapnet.sim import HandoverPath

    path = HandoverPath(centre_m=(0.22, 0.02, 0.13), amplitude_m=(0.003, 0.004, 0.002), period_s=2.5)
    with SimCell(seed=0, bricks=4, tool="gripper", handover=path) as sim:
        drv = make_driver("sim", sim.cell.arm, cell=sim, tool="gripper")
        drv.connect()
        hid = sim.handover_id
        res = run_handover(sim, drv, sim.cell, method="sad",
                           truth=lambda: next(o.position for o in sim.truth() if o.id == hid))
        assert res.holding is True and res.closed_at_frame is not None
        assert np.median(res.fix_errors_m) < 0.005
        assert next(o.region for o in sim.truth() if o.id == hid) == "held"


@pytest.mark.slow
def test_handover_finds_a_brick_brought_in_after_empty_frames():
    """The first frames show nothing near (the hand not there yet: blank views); the loop keeps
    looking afresh and takes the brick once it shows, instead of tracking nothing for ever."""
    from rapnet.pipeline import run_handover
    from rapnet.sim import HandoverPath
    from rapnet.types import StereoPair

    class LateHand:
        def __init__(self, sim, empty):
            self.sim, self.empty, self.n = sim, empty, 0

        def capture(self):
            pair = self.sim.capture()
            self.n += 1
            if self.n > self.empty:
                return pair
            blank = np.full_like(pair.left, 90)
            return StereoPair(blank, blank.copy(), True, pair.calibration)

    path = HandoverPath(centre_m=(0.22, 0.02, 0.13), amplitude_m=(0.003, 0.004, 0.002), period_s=2.5)
    with SimCell(seed=0, bricks=4, tool="gripper", handover=path) as sim:
        drv = make_driver("sim", sim.cell.arm, cell=sim, tool="gripper")
        drv.connect()
        hid = sim.handover_id
        res = run_handover(LateHand(sim, 4), drv, sim.cell, method="sad", max_frames=60)
        assert res.decisions[:4] == ["wait"] * 4
        assert res.holding is True and res.closed_at_frame is not None and res.closed_at_frame >= 4
        assert next(o.region for o in sim.truth() if o.id == hid) == "held"


def test_a_failed_spot_is_passed_over_for_another_brick(sim):
    """One brick is always located 3 cm too high: after its miss the loop takes the others."""

    class OneBad(TruthLocator):
        def locate(self, left, right):
            res = super().locate(left, right)
            for t in res.targets:
                if t.extra["true_id"] == self.bad:
                    t.centre_base_m = t.centre_base_m + [0.0, 0.0, 0.03]
            return res

    loc = OneBad(sim)
    loc.bad = next(o.id for o in sim.truth() if o.label and o.region == "tray")
    loop, _ = _loop(sim, loc, max_failures=2)
    res = loop.run()
    results = [p.result for p in res.picks]
    assert sum(p.outcome == "sorted" for p in res.picks) == 3 and "missed" in results
    for a, b in zip(results, results[1:]):           # never the failed spot twice in a row
        assert not (a == "missed" and b == "missed")
    assert res.picks[-1].result == "missed"
    assert res.stop_reason == "1 located brick(s) left, each where a pick has failed"


def test_pick_command_chooses_its_own_opengl_backend(tmp_path):
    """`rapnet pick` as the README runs it: no MUJOCO_GL in the environment."""
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    res = subprocess.run([sys.executable, "-m", "rapnet", "pick", "--method", "sad", "--bricks", "2", "--max-picks", "1",
                          "--quiet", "--strip", str(tmp_path / "s.png"), "--json", str(tmp_path / "p.json")],
                         env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert (tmp_path / "s.png").is_file() and "sorted" in res.stdout


def test_a_doubtful_target_is_picked_only_when_no_sure_one_is_left(sim):
    """The brick the loop would take first is marked doubtful: it is taken last instead."""
    from rapnet.pipeline import EpisodeResult

    probe, _ = _loop(sim, TruthLocator(sim))
    plan, located, _ = probe.look(EpisodeResult())
    first = next(t for t in located.targets if t.id == plan.picks[0].target.id).extra["true_id"]
    top = next(o.top for o in sim.truth() if o.id == first)

    class OneDoubtful(TruthLocator):
        def locate(self, left, right):
            res = super().locate(left, right)
            for t in res.targets:
                if t.extra["true_id"] == first:
                    t.doubt = "its ROI match and the detection disparity disagree"
            return res

    loop, _ = _loop(sim, OneDoubtful(sim))
    res = loop.run()
    assert res.score["sorted"] == 4 and len(res.picks) == 4
    assert [bool(np.allclose(p.position, top)) for p in res.picks] == [False, False, False, True]
