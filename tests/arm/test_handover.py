import numpy as np
import pytest

from rapnet.arm.handover import Action, HandoverConfig, HandoverController
from rapnet.arm.kinematics import load_arm
from rapnet.errors import ConfigError


@pytest.fixture
def ctl():
    return HandoverController(load_arm(), HandoverConfig(tolerance=0.005, hold_frames=3, lost_frames=4))


def test_grasps_once_the_object_is_held_steady(ctl):
    rng = np.random.default_rng(0)
    centre = np.array([0.24, 0.03, 0.12])
    moving = [centre + [0.01 * k, 0.0, 0.0] for k in range(4)]         # brought in: 10 mm a frame
    steady = [centre + rng.normal(0, 0.001, 3) for _ in range(3)]       # then held with a tremor
    actions = [ctl.step(p).action for p in moving + steady]
    assert actions[:-1] == [Action.WAIT] * 6 and actions[-1] == Action.GRASP
    d = HandoverController(load_arm(), ctl.config)
    for p in steady:
        last = d.step(p)
    assert np.linalg.norm(last.position - np.mean(steady, axis=0)) < 1e-12
    assert ctl.step(centre).action == Action.WAIT       # one grasp only


def test_a_jump_restarts_the_count(ctl):
    p = np.array([0.24, 0.0, 0.12])
    ctl.step(p), ctl.step(p)
    assert ctl.step(p + [0.0, 0.02, 0.0]).action == Action.WAIT
    assert ctl.step(p + [0.0, 0.02, 0.0]).action == Action.WAIT   # the window still holds the jump


def test_lost_object_waits_then_gives_up(ctl):
    assert [ctl.step(None).action for _ in range(4)] == [Action.WAIT] * 3 + [Action.GIVE_UP]


def test_losing_the_object_clears_the_window(ctl):
    p = np.array([0.24, 0.0, 0.12])
    ctl.step(p), ctl.step(p), ctl.step(None)
    assert ctl.step(p).action == Action.WAIT


def test_out_of_reach_object_is_not_grasped(ctl):
    far = np.array([0.5, 0.0, 0.1])
    d = [ctl.step(far) for _ in range(3)][-1]
    assert d.action == Action.WAIT and "reach" in d.reason


def test_bad_config():
    with pytest.raises(ConfigError):
        HandoverConfig(tolerance=0)
    with pytest.raises(ConfigError):
        HandoverConfig(hold_frames=0)
