"""Shared fixtures of the arm tests: a driver that only records what its hooks receive."""

import numpy as np
import pytest

from rapnet.arm.driver import ArmDriver


class RecordingDriver(ArmDriver):
    """A driver that only records what its hooks receive."""

    driver_name = "recording"

    def __init__(self, arm):
        super().__init__(arm)
        self.sent = []
        self.q = np.array(arm.home)
        self.suction = []
        self.stopped = False
        self.fail_at = None   # raise ArmAlarm once this many motions were recorded

    def _connect(self):
        pass

    def _disconnect(self):
        pass

    def _fail(self):
        if self.fail_at is not None and len(self.sent) >= self.fail_at:
            from rapnet.arm.driver import ArmAlarm

            raise ArmAlarm("recording driver: alarm injected by the test")

    def _move_joints(self, q, wait):
        self._fail()
        self.sent.append(("joints", np.array(q)))
        self.q = np.array(q)

    def _move_linear(self, q, wait):
        self._fail()
        self.sent.append(("linear", np.array(q)))
        self.q = np.array(q)

    def _set_suction(self, on):
        self.suction.append(on)

    def _joints(self):
        return self.q

    def _emergency_stop(self):
        self.stopped = True

@pytest.fixture(scope="session")
def recording_driver():
    """The RecordingDriver class (session-scoped, so hypothesis tests may use it)."""
    return RecordingDriver
