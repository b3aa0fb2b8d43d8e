"""The ``sim`` arm driver: the arm of a :class:`rapnet.sim.SimCell`, behind :class:`ArmDriver`.

Motions are joint-space interpolations at the joint speeds (a move lasts
:func:`rapnet.arm.kinematics.joint_time`); ``linear`` moves follow the straight tool path
in 5 mm pieces. Physics steps while the arm moves, so held bricks follow the tool and
released ones fall. Moves queue like on the real arm: ``wait=False`` returns at once and
the motion happens as simulated time passes (:meth:`SimDriver.advance`, :meth:`SimDriver.wait`).

Alarms stop the arm and are raised as :class:`ArmAlarm` from the call that ran into them;
they stay in :meth:`alarms` and refuse every further motion until :meth:`clear_alarms`:

- the tool pressing more than 1 mm into the tray, a bin or the table (a collision);
- an emergency stop (the arm freezes where it is; the vacuum keeps what it holds).

Suction on attaches the brick whose body is within 3 mm of the cup's face, at once or as
soon as the cup comes that close while the suction stays on; off drops it. The gripper
closes on an object whose centre lies within 12 mm of the tool point (e.g. the scripted
handover brick). :meth:`SimDriver.holding` reads back what is held (a vacuum sensor): a pick
over nothing leaves it None.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from rapnet.arm.driver import ArmAlarm, ArmDriver, register_driver
from rapnet.arm.kinematics import ArmModel, fk, ik, joint_time
from rapnet.errors import ConfigError

__all__ = ["SimDriver"]

_LINEAR_STEP_M = 0.005
_MAX_WAIT_S = 600.0


@register_driver("sim")
class SimDriver(ArmDriver):
    """The simulated arm.

    Args:
        arm: the arm model; must be the cell's.
        tool: the tool (default the arm's default); must be the one the cell was built with.
        cell: a :class:`rapnet.sim.SimCell`; when None one is built from ``cell_options``
            (``cell``, ``scene``, ``rig``, ``seed``, ``bricks``, ``handover``; see SimCell)
            and closed on :meth:`disconnect`.
    """

    def __init__(self, arm: ArmModel, tool: Optional[str] = None, cell=None, **cell_options) -> None:
        super().__init__(arm, tool)
        self._owns = cell is None
        if cell is None:
            from rapnet.sim.cell import SimCell

            cell = SimCell(tool=self.tool, **cell_options)
        elif cell_options:
            raise ConfigError(f"sim driver: give either cell= or cell options, not both ({sorted(cell_options)})")
        if cell.cell.arm != arm:
            raise ConfigError(f"sim driver: the arm model {arm.name!r} differs from the simulated cell's "
                              f"{cell.cell.arm.name!r}; build the cell from the same arm config")
        if cell.tool != arm.tool(self.tool):
            raise ConfigError(f"sim driver: tool {self.tool!r} differs from the cell's tool {cell.tool_name!r}")
        self.sim = cell
        self._t: list[float] = []          # waypoint times (absolute simulated seconds)
        self._q: list[np.ndarray] = []     # waypoint joints
        self._alarm_list: list[str] = []
        self._suction = False
        self._gripper = False
        self._start_contacts: set = set()

    # ------------------------------------------------------------------ readback
    @property
    def sim_time(self) -> float:
        """Simulated seconds (advances only while :meth:`advance`/:meth:`wait` or a waiting move runs)."""
        return self.sim.sim_time

    @property
    def busy(self) -> bool:
        """True while queued motion remains."""
        return bool(self._t)

    def holding(self) -> Optional[int]:
        """Id of the object the tool holds (:attr:`rapnet.sim.TrueObject.id`), or None: the vacuum sensor."""
        return self.sim.held

    def vacuum(self) -> bool:
        """Suction on and the cup sealed on an object."""
        return self._suction and self.sim.held is not None

    # ------------------------------------------------------------------- hooks
    def _connect(self) -> None:
        self.sim.set_arm(self.sim.arm_q)

    def _disconnect(self) -> None:
        self._t, self._q = [], []
        if self._owns:
            self.sim.close()

    def _queue_end(self) -> tuple[float, np.ndarray]:
        if self._t:
            return self._t[-1], self._q[-1]
        return self.sim.sim_time, self.sim.arm_q.copy()

    def _refuse_if_alarmed(self) -> None:
        if self._alarm_list:
            raise ArmAlarm(f"sim arm is in alarm ({'; '.join(self._alarm_list)}): call clear_alarms() first")

    def _enqueue(self, waypoints: list[np.ndarray], wait: bool) -> None:
        self._refuse_if_alarmed()
        if not self._t:
            self._start_contacts = set(self.sim.tool_contacts())
            self._t, self._q = [self.sim.sim_time], [self.sim.arm_q.copy()]
        for q in waypoints:
            self._t.append(self._t[-1] + joint_time(self.arm, self._q[-1], q))
            self._q.append(np.asarray(q, np.float64).copy())
        if wait:
            self.wait()

    def _move_joints(self, q: np.ndarray, wait: bool) -> None:
        self._enqueue([q], wait)

    def _move_linear(self, q: np.ndarray, wait: bool) -> None:
        _, q0 = self._queue_end()
        p0, _ = fk(self.arm, q0, tool=self.tool)
        p1, _ = fk(self.arm, q, tool=self.tool)
        n = max(1, int(math.ceil(np.linalg.norm(p1 - p0) / _LINEAR_STEP_M)))
        wps = []
        for s in np.linspace(0.0, 1.0, n + 1)[1:-1]:
            qs = ik(self.arm, p0 + s * (p1 - p0), 0.0, tool=self.tool)
            qs[3] = q0[3] + s * (q[3] - q0[3])
            wps.append(qs)
        self._enqueue(wps + [q], wait)

    def _set_suction(self, on: bool) -> None:
        self._suction = on
        if on:
            self.sim.attach("suction")
        elif not self._gripper:
            self.sim.release()

    def _set_gripper(self, closed: bool) -> None:
        self._gripper = closed
        if closed:
            self.sim.attach("gripper")
        elif not self._suction:
            self.sim.release()

    def _joints(self) -> np.ndarray:
        return self.sim.arm_q.copy()

    def _alarms(self) -> list[str]:
        return list(self._alarm_list)

    def _clear_alarms(self) -> None:
        self._alarm_list = []

    def _emergency_stop(self) -> None:
        self._halt()
        self._alarm_list.append(f"emergency stop at t={self.sim_time:.3f} s")

    # ------------------------------------------------------------------ motion
    def _halt(self) -> None:
        self._t, self._q = [], []
        self.sim.set_arm(self.sim.arm_q)

    def _interp(self, t: float) -> tuple[np.ndarray, np.ndarray, bool]:
        ts = self._t
        if t >= ts[-1]:
            return self._q[-1], np.zeros(4), True
        k = max(0, int(np.searchsorted(ts, t, side="right")) - 1)
        dt = ts[k + 1] - ts[k]
        s = 0.0 if dt <= 0 else (t - ts[k]) / dt
        qd = np.zeros(4) if dt <= 0 else (self._q[k + 1] - self._q[k]) / dt
        return self._q[k] + s * (self._q[k + 1] - self._q[k]), qd, False

    def _tick(self) -> None:
        """One physics step with the arm where its queue puts it; raises ArmAlarm on a collision."""
        moving = bool(self._t)
        done = False
        if moving:
            q, qd, done = self._interp(self.sim.sim_time)
            self.sim.set_arm(q, qd)
        self.sim.step(1)
        if moving:
            new = set(self.sim.tool_contacts()) - self._start_contacts
            if new:
                self._halt()
                p, _ = fk(self.arm, self.sim.arm_q, tool=self.tool)
                msg = (f"collision: the tool hit {', '.join(sorted(new))} at tool point "
                       f"({p[0] * 1000:.1f}, {p[1] * 1000:.1f}, {p[2] * 1000:.1f}) mm (base frame), "
                       f"t={self.sim_time:.3f} s; the arm stopped")
                self._alarm_list.append(msg)
                raise ArmAlarm(msg)
            if done:
                self._t, self._q = [], []
        if self._suction and self.sim.held is None:
            self.sim.attach("suction")

    def advance(self, seconds: float) -> None:
        """Let ``seconds`` of simulated time pass (the arm follows its queue, physics runs).

        Raises:
            ArmAlarm: the arm collided on the way (it stopped there).
        """
        self._require()
        n = int(round(float(seconds) / self.sim.timestep))
        for _ in range(max(0, n)):
            self._tick()

    def wait(self) -> None:
        """Run until the queued motion has finished (at most 600 simulated seconds).

        Raises:
            ArmAlarm: the arm collided on the way, or the motion did not end.
        """
        self._require()
        limit = self.sim.sim_time + _MAX_WAIT_S
        while self._t:
            if self.sim.sim_time > limit:
                self._halt()
                raise ArmAlarm(f"sim arm motion did not finish within {_MAX_WAIT_S:.0f} simulated seconds")
            self._tick()
