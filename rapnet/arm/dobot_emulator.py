"""A byte-level Dobot Magician on a pseudo-terminal, for tests and for trying the driver
without an arm.

:class:`DobotEmulator` opens a pty (``os.openpty``); a driver opens ``emulator.port``
with pyserial exactly as it would open ``/dev/ttyUSB0``. A thread parses every frame
(bad frames, unknown ids and wrong parameter lengths are recorded in ``errors``: a test
fails on them), answers as the arm does, and runs the command queue: queued PTP moves
take the time their joint velocities give (times ``time_scale``), the queue index
advances as each command finishes, and a target outside the emulator's own joint limits
raises an alarm and stalls the queue there, as the real arm does.

Faults on demand: ``mute`` (stop answering, still obeying), ``garble(n, kind)`` (the next
``n`` replies short, with a bad checksum, or behind line noise), ``vanish_on(cmd_id)``
(the device disappears when that command arrives), ``refuse_next_move(code)`` and
``raise_alarm(code)``.

Run one from a shell with ``rapnet arm emulate`` and point ``--port`` of another
command at the printed path.
"""

from __future__ import annotations

import math
import os
import select
import struct
import threading
import time
import tty
from collections import deque
from typing import Optional

import numpy as np

from rapnet.arm import dobot_protocol as P
from rapnet.arm.kinematics import ArmModel, ik, load_arm

__all__ = ["DobotEmulator"]

_HOMING_POSE = (0.0, 0.0, 0.0, 0.0)


class DobotEmulator:
    """A fake Magician. Use as a context manager, or call :meth:`close`.

    Args:
        arm: geometry and joint limits (default: the shipped Magician model).
        limits_deg: (4, 2) the emulated arm's own joint limits, degrees (default: the arm's).
        time_scale: multiplies every motion's duration (tests use ~0.02).
        queue_size: queue capacity reported by id 247.

    State for tests: ``joints`` (deg), ``suction`` / ``gripper`` ((enabled, on) pairs),
    ``alarms`` (set of codes), ``running`` (queue executing), ``force_stops`` (count),
    ``queue`` (pending), ``current_index``, ``received`` (every good frame), ``errors``.
    """

    def __init__(self, arm: Optional[ArmModel] = None, limits_deg=None, time_scale: float = 1.0,
                 queue_size: int = 32) -> None:
        self.arm = arm or load_arm()
        self.limits = (np.asarray(limits_deg, np.float64) if limits_deg is not None else
                       np.degrees([[j.lo, j.hi] for j in self.arm.joints]))
        self.time_scale = float(time_scale)
        self.queue_size = int(queue_size)
        self.joints = np.degrees(np.asarray(self.arm.home, np.float64))
        self.suction = (0, 0)
        self.gripper = (0, 0)
        self.alarms: set[int] = set()
        self.running = False
        self.force_stops = 0
        self.queue: deque = deque()
        self.current_index = 0
        self.next_index = 1
        self.received: list[P.Frame] = []
        self.errors: list[str] = []
        self.params: dict[str, tuple] = {"ptp_joint_params": (200.0,) * 4 + (200.0,) * 4,
                                         "ptp_common_params": (100.0, 100.0), "end_effector_params": (0.0,) * 3}
        self.mute = False
        self._garble: list[str] = []
        self._vanish_on: Optional[int] = None
        self._refuse: Optional[int] = None
        self._motion = None          # (index, start deg, target deg, t0, duration)
        self._stalled = False
        self.vanished = False
        self._lock = threading.RLock()
        self._parser = P.FrameParser()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="dobot-emulator", daemon=True)
        self._thread.start()

    # -- faults -----------------------------------------------------------------------
    def garble(self, n: int = 1, kind: str = "short") -> None:
        """Spoil the next ``n`` replies: 'short' (cut), 'checksum' (wrong), 'noise' (junk first, then a good frame)."""
        if kind not in ("short", "checksum", "noise"):
            raise ValueError(f"kind must be short, checksum or noise, got {kind!r}")
        with self._lock:
            self._garble += [kind] * n

    def vanish_on(self, cmd_id: int) -> None:
        """Disappear (close the pty) as soon as a frame with this id arrives."""
        self._vanish_on = cmd_id

    def vanish(self) -> None:
        with self._lock:
            if not self.vanished:
                self.vanished = True
                self._halt_motion()
                for fd in (self._master, self._slave):
                    try:
                        os.close(fd)
                    except OSError:
                        pass

    def refuse_next_move(self, code: int = 0x12) -> None:
        """The next PTP command raises alarm ``code`` and stalls the queue."""
        self._refuse = code

    def raise_alarm(self, code: int) -> None:
        with self._lock:
            self.alarms.add(code)

    # -- lifecycle --------------------------------------------------------------------
    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.vanish()

    def __enter__(self) -> "DobotEmulator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def sent_ids(self) -> list[int]:
        return [f.id for f in self.received]

    # -- the device -------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set() and not self.vanished:
            try:
                r, _, _ = select.select([self._master], [], [], 0.002)
                data = os.read(self._master, 4096) if r else b""
            except (OSError, ValueError):
                return
            with self._lock:
                if data:
                    for f in self._parser.feed(data):
                        self._handle(f)
                        if self.vanished:
                            return
                    self.errors += self._parser.errors
                    self._parser.errors.clear()
                self._step(time.monotonic())

    def _reply(self, f: P.Frame, params: bytes = b"") -> None:
        if self.mute or self.vanished:
            return
        out = P.encode(f.id, f.ctrl, params)
        if self._garble:
            kind = self._garble.pop(0)
            if kind == "short":
                out = out[:max(3, len(out) - 3)]
            elif kind == "checksum":
                out = out[:-1] + bytes([(out[-1] + 1) & 0xFF])
            else:
                out = b"\x13\xaa\x07\xaa" + out
        try:
            os.write(self._master, out)
        except OSError:
            pass

    def _expect(self, f: P.Frame, layout: str) -> Optional[tuple]:
        try:
            return P.unpack(layout, f.params)
        except struct.error:
            self.errors.append(f"{f.name}: expected {struct.calcsize(P.LAYOUT[layout])} parameter bytes, "
                               f"got {len(f.params)}")
            return None

    def _handle(self, f: P.Frame) -> None:
        self.received.append(f)
        if self._vanish_on is not None and f.id == self._vanish_on:
            self.vanish()
            return
        name = P.CMD_NAME.get(f.id)
        if name is None:
            self.errors.append(f"unknown command id {f.id} (ctrl {f.ctrl}, {len(f.params)} bytes)")
            self._reply(f)
            return
        if f.queued:
            if not f.rw:
                self.errors.append(f"{name}: queued read makes no sense (ctrl {f.ctrl})")
            if name in ("ptp", "home", "suction", "gripper", "ptp_joint_params", "ptp_common_params",
                        "end_effector_params", "ptp_coordinate_params", "ptp_jump_params"):
                if name in P.LAYOUT and self._expect(f, name) is None:
                    self._reply(f)
                    return
                if len(self.queue) >= self.queue_size:
                    self.errors.append(f"{name}: queued into a full queue")
                idx = self.next_index
                self.next_index += 1
                self.queue.append((idx, f))
                self._reply(f, struct.pack("<Q", idx))
            else:
                self.errors.append(f"{name} cannot be queued")
                self._reply(f)
            return
        self._immediate(name, f)

    def _immediate(self, name: str, f: P.Frame) -> None:
        if name == "get_pose":
            self._reply(f, P.pack("get_pose", *self._cartesian(), *self._pose_now()))
        elif name == "alarms":
            if f.rw:
                self.alarms.clear()
                self._reply(f)
            else:
                self._reply(f, P.encode_alarms(self.alarms))
        elif name == "queue_index":
            self._reply(f, struct.pack("<Q", self.current_index))
        elif name == "queue_left_space":
            self._reply(f, struct.pack("<I", self.queue_size - len(self.queue)))
        elif name == "queue_start":
            self.running = True
            self._reply(f)
        elif name == "queue_stop":
            self.running = False
            self._reply(f)
        elif name == "queue_force_stop":
            self.running = False
            self.force_stops += 1
            self._halt_motion()
            self._reply(f)
        elif name == "queue_clear":
            self.queue.clear()
            self._stalled = False
            self._reply(f)
        elif name in ("suction", "gripper", "ptp_joint_params", "ptp_common_params", "end_effector_params",
                      "ptp_coordinate_params", "ptp_jump_params"):
            if not f.rw:
                self._reply(f, P.pack(name, *self._state(name)))
                return
            v = self._expect(f, name)
            if v is not None:
                self._apply(name, v)
            self._reply(f)
        else:
            self.errors.append(f"{name} sent as an immediate command (ctrl {f.ctrl}); it must be queued")
            self._reply(f)

    def _state(self, name):
        return getattr(self, name) if name in ("suction", "gripper") else self.params[name]

    def _apply(self, name: str, v: tuple) -> None:
        if name == "suction":
            self.suction = (int(v[0]), int(v[1]))
        elif name == "gripper":
            self.gripper = (int(v[0]), int(v[1]))
        else:
            self.params[name] = tuple(v)

    # -- the queue ----------------------------------------------------------------------
    def _pose_now(self) -> np.ndarray:
        if self._motion is None:
            return self.joints.copy()
        _, a, b, t0, dur = self._motion
        s = min(1.0, (time.monotonic() - t0) / dur) if dur > 0 else 1.0
        return a + s * (b - a)

    def _cartesian(self) -> tuple[float, float, float, float]:
        j = np.radians(self._pose_now())
        r = (self.arm.rear_arm * math.sin(j[1]) + self.arm.forearm * math.cos(j[2])) * 1000 + self.params[
            "end_effector_params"][0]
        z = (self.arm.rear_arm * math.cos(j[1]) - self.arm.forearm * math.sin(j[2])) * 1000
        return r * math.cos(j[0]), r * math.sin(j[0]), z, math.degrees(j[0] + j[3])

    def _halt_motion(self) -> None:
        if self._motion is not None:
            self.joints = self._pose_now()
            self._motion = None

    def _duration(self, target: np.ndarray) -> float:
        v = np.asarray(self.params["ptp_joint_params"][:4]) * self.params["ptp_common_params"][0] / 100.0
        return float(np.max(np.abs(target - self.joints) / np.maximum(v, 1e-6))) * self.time_scale

    def _limit_alarm(self, target: np.ndarray) -> Optional[int]:
        for i, (v, (lo, hi)) in enumerate(zip(target, self.limits)):
            if v > hi + 1e-4:
                return 0x40 + 2 * i
            if v < lo - 1e-4:
                return 0x41 + 2 * i
        return None

    def _ptp_target(self, f: P.Frame) -> tuple[Optional[np.ndarray], Optional[int]]:
        mode, *v = P.unpack("ptp", f.params)
        if mode in (P.PTP_MODE["movj_angle"], P.PTP_MODE["movl_angle"], P.PTP_MODE["jump_angle"]):
            return np.asarray(v, np.float64), None
        if mode in (P.PTP_MODE["movj_xyz"], P.PTP_MODE["movl_xyz"], P.PTP_MODE["jump_xyz"]):
            t = self.arm.tool()
            p = np.array([v[0], v[1], v[2]]) / 1000.0
            rho = math.hypot(p[0], p[1])
            fwd = self.params["end_effector_params"][0] / 1000.0
            scale = (rho - fwd + t.forward) / rho if rho > 1e-9 else 1.0
            p = np.array([p[0] * scale, p[1] * scale, p[2] + self.arm.shoulder_height - t.down])
            try:
                q = ik(self.arm, p, math.radians(v[3]))
            except Exception:
                return None, 0x12
            return np.degrees(q), None
        self.errors.append(f"ptp: unsupported mode {mode}")
        return None, 0x01

    def _step(self, now: float) -> None:
        if self._motion is not None:
            idx, _, b, t0, dur = self._motion
            if now - t0 >= dur:
                self.joints = b
                self._motion = None
                self.current_index = idx
            return
        if not self.running or self._stalled or not self.queue:
            return
        idx, f = self.queue[0]
        name = P.CMD_NAME[f.id]
        target = None
        if name == "ptp":
            target, alarm = self._ptp_target(f)
            if alarm is None and self._refuse is not None:
                alarm, self._refuse = self._refuse, None
            if alarm is None:
                alarm = self._limit_alarm(target)
            if alarm is not None:
                self.alarms.add(alarm)
                self._stalled = True          # the index stops advancing here
                return
        elif name == "home":
            target = np.asarray(_HOMING_POSE, np.float64)
        self.queue.popleft()
        if target is not None:
            self._motion = (idx, self.joints.copy(), target, now, self._duration(target))
            return
        v = self._expect(f, name)
        if v is not None:
            self._apply(name, v)
        self.current_index = idx
