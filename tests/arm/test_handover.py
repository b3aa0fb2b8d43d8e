import numpy as np
import pytest

from rapnet.arm.handover import Action, HandoverConfig, HandoverController
from rapnet.arm.kinematics import load_arm
from rapnet.errors import ConfigError


@pytest.fixture
def ctl():
    return HandoverController(load_arm(), HandoverConfig(tolerance=0.005, hold_frames=3, lost_frames=4, max_step=0.02))


def test_follows_in_bounded_steps_then_closes_when_steady(ctl):
    tool = np.array([0.20, 0.0, 0.10])
    obj = np.array([0.26, 0.03, 0.12])
    actions = []
    for _ in range(20):
        d = ctl.step(obj, tool)
        actions.append(d.action)
        if d.action == Action.CLOSE:
            break
        assert d.action == Action.MOVE
        assert np.linalg.norm(d.position - tool) <= 0.02 + 1e-12
        tool = d.position          # the arm got there
    assert actions[-1] == Action.CLOSE
    assert actions[-4:-1] == [Action.MOVE] * 3          # 2 frames within tolerance, the 3rd closes
    assert np.linalg.norm(tool - obj) <= 0.005


def test_a_moving_object_resets_the_count(ctl):
    tool = np.array([0.25, 0.0, 0.1])
    assert ctl.step(tool, tool).action == Action.MOVE
    assert ctl.step(tool + [0.0, 0.02, 0.0], tool).action == Action.MOVE   # jumped away
    assert ctl.steady == 0


def test_lost_object_waits_then_gives_up(ctl):
    tool = np.array([0.25, 0.0, 0.1])
    assert [ctl.step(None, tool).action for _ in range(4)] == [Action.WAIT] * 3 + [Action.GIVE_UP]


def test_out_of_reach_object_is_not_chased(ctl):
    d = ctl.step(np.array([0.5, 0.0, 0.1]), np.array([0.32, 0.0, 0.1]))
    assert d.action == Action.WAIT and "reach" in d.reason


def test_bad_config():
    with pytest.raises(ConfigError):
        HandoverConfig(tolerance=0)
