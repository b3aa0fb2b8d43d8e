"""One interface for every arm driver (the MuJoCo sim, the Dobot over serial), with the
limits enforced here, before anything is sent.

A driver subclasses :class:`ArmDriver` and implements the ``_``-prefixed hooks; the public
methods check the connection and every motion against the arm's limits first
(:func:`rapnet.arm.kinematics.check_joints`), so no driver ever receives a command outside
them. Each motion returns the joint angles actually sent.

Drivers are built by name: ``make_driver("sim", arm, **options)``.
"""

from __future__ import annotations

import abc
import math
from typing import Callable, Optional

import numpy as np

from rapnet.arm.kinematics import ArmModel, check_joints, fk, ik
from rapnet.errors import ConfigError, NotConnectedError, RapnetError

__all__ = ["ArmDriver", "ArmAlarm", "register_driver", "make_driver", "driver_names"]

_DRIVERS: dict[str, Callable[..., "ArmDriver"]] = {}


class ArmAlarm(RapnetError, RuntimeError):
    """The arm reported an alarm (e.g. a target it refused) or stopped mid-motion."""


def register_driver(name: str):
    """Class decorator: make a driver class buildable by ``make_driver(name, ...)``."""
    def deco(cls):
        _DRIVERS[name] = cls
        cls.driver_name = name
        return cls
    return deco


def driver_names() -> list[str]:
    return sorted(_DRIVERS)


def make_driver(name: str, arm: ArmModel, **options) -> "ArmDriver":
    if name not in _DRIVERS and name.isidentifier():   # built-in drivers register on import
        import importlib.util

        if importlib.util.find_spec(f"rapnet.arm.{name}") is not None:
            importlib.import_module(f"rapnet.arm.{name}")
    if name not in _DRIVERS:
        raise ConfigError(f"unknown arm driver {name!r}; known: {', '.join(driver_names()) or 'none'}")
    return _DRIVERS[name](arm, **options)


class ArmDriver(abc.ABC):
    """An arm behind one interface: connect, home, move, suction/gripper, pose, alarms,
    emergency stop, disconnect. Angles in radians, positions in metres (base frame)."""

    driver_name = "abstract"

    def __init__(self, arm: ArmModel, tool: Optional[str] = None) -> None:
        self.arm = arm
        arm.tool(tool)  # unknown tool names fail here, not at the first motion
        self.tool = tool or arm.default_tool
        self._connected = False

    # -- lifecycle -------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self._connected

    def connect(self) -> None:
        self._connect()
        self._connected = True

    def disconnect(self) -> None:
        if self._connected:
            try:
                self._disconnect()
            finally:
                self._connected = False

    def __enter__(self) -> "ArmDriver":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.disconnect()

    def _require(self) -> None:
        if not self._connected:
            raise NotConnectedError(f"{self.driver_name} arm is not connected: call connect() first")

    # -- motion ----------------------------------------------------------------------
    def home(self) -> np.ndarray:
        """Move to the configured home pose; returns the joint angles sent."""
        return self.move_joints(self.arm.home)

    def move_joints(self, q, wait: bool = True) -> np.ndarray:
        """Move to joint angles ``q`` (checked against every limit first)."""
        self._require()
        q = check_joints(self.arm, q, what=f"{self.driver_name} joint move")
        self._move_joints(q, wait)
        return q

    def move_to(self, position, yaw: float = 0.0, linear: bool = False, wait: bool = True,
                yaw_period: Optional[float] = None) -> np.ndarray:
        """Move the tool point to ``position`` (base frame, metres) with tool yaw ``yaw``.

        The target is solved (and so checked) by IK before anything is sent; ``linear``
        asks for a straight tool path where the driver supports it (every point of it is
        checked too). Returns the target joint angles.
        """
        self._require()
        q = ik(self.arm, position, yaw, tool=self.tool, yaw_period=yaw_period)
        if linear:
            start = self.joints()
            p0, _ = fk(self.arm, start, tool=self.tool)
            p1 = np.asarray(position, np.float64)
            n = max(2, int(math.ceil(np.linalg.norm(p1 - p0) / 0.005)) + 1)
            for s in np.linspace(0.0, 1.0, n)[1:-1]:   # every intermediate point must be reachable
                ik(self.arm, p0 + s * (p1 - p0), yaw, tool=self.tool, yaw_period=yaw_period)
        self._move_linear(q, wait) if linear else self._move_joints(q, wait)
        return q

    def set_suction(self, on: bool) -> None:
        self._require()
        self._set_suction(bool(on))

    def set_gripper(self, closed: bool) -> None:
        self._require()
        self._set_gripper(bool(closed))

    def joints(self) -> np.ndarray:
        """The arm's current joint angles (4,), radians."""
        self._require()
        return np.asarray(self._joints(), np.float64)

    def pose(self) -> tuple[np.ndarray, float]:
        """The tool point (3,) in the base frame and the tool yaw, from the current joints."""
        return fk(self.arm, self.joints(), tool=self.tool)

    def alarms(self) -> list[str]:
        self._require()
        return list(self._alarms())

    def clear_alarms(self) -> None:
        self._require()
        self._clear_alarms()

    def emergency_stop(self) -> None:
        """Stop now (works even half-connected: a stop must never be refused)."""
        self._emergency_stop()

    # -- hooks a driver implements ---------------------------------------------------
    @abc.abstractmethod
    def _connect(self) -> None: ...

    @abc.abstractmethod
    def _disconnect(self) -> None: ...

    @abc.abstractmethod
    def _move_joints(self, q: np.ndarray, wait: bool) -> None: ...

    def _move_linear(self, q: np.ndarray, wait: bool) -> None:
        self._move_joints(q, wait)

    @abc.abstractmethod
    def _set_suction(self, on: bool) -> None: ...

    def _set_gripper(self, closed: bool) -> None:
        raise ConfigError(f"the {self.driver_name} driver has no gripper")

    @abc.abstractmethod
    def _joints(self) -> np.ndarray: ...

    def _alarms(self) -> list[str]:
        return []

    def _clear_alarms(self) -> None:
        pass

    @abc.abstractmethod
    def _emergency_stop(self) -> None: ...
