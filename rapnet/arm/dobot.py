"""The Dobot Magician over USB serial (115200 8N1): a thin driver of our own on pyserial.

Built by name: ``make_driver("dobot", arm, port="/dev/ttyUSB0")``. Every motion has been
checked against the arm's limits by :class:`~rapnet.arm.driver.ArmDriver` before it gets
here, and goes out as a queued PTP "MOVJ by angles" (mode 4; straight tool paths as
"MOVL by angles", mode 5), so the arm's own inverse kinematics is never asked.

What the driver does that the pydobot family does not:

- starts the command queue on connect (nothing moves until it runs), after a force stop
  and a clear, so commands left over from an earlier session never run;
- frames replies properly (:class:`~rapnet.arm.dobot_protocol.FrameParser`: resync on
  ``AA AA``, length and checksum checked) and times out every read;
- waits for a queued command on the queue index *and* polls the alarms, with a timeout
  from the move's own duration: an unreachable target (the arm raises an alarm and its
  index stops advancing) becomes an :class:`~rapnet.arm.driver.ArmAlarm`, never a hang;
- on any alarm, timeout or garbled exchange stops the arm (force stop, queue clear,
  suction off) before raising;
- a lost port (serial error, device gone mid-command) raises
  :class:`~rapnet.errors.NotConnectedError` and marks the driver disconnected.

Joint convention: the Magician's J1..J4 are ours, in degrees, with the same zeros and
signs (J1 about the vertical, 0 = forward, positive to the left; J2 the rear arm from the
vertical, positive forward; J3 the forearm from the horizontal, positive down; J4 the
servo, tool yaw r = J1 + J4). ``joint_sign`` / ``joint_zero_deg`` change that for an arm
whose homing left an offset. The arm's own Cartesian frame (mm, origin at the shoulder,
x including the end-effector bias) is converted at the edge: :meth:`DobotDriver.dobot_pose`
gives it raw; :meth:`pose` is our FK of the reported joints, base frame, metres.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from typing import Optional, Sequence

import numpy as np

from rapnet.arm import dobot_protocol as P
from rapnet.arm.driver import ArmAlarm, ArmDriver, register_driver
from rapnet.arm.kinematics import ArmModel, joint_time
from rapnet.errors import ConfigError, NotConnectedError

__all__ = ["DobotDriver", "DobotTimeout", "find_dobot_port"]

_USB_VIDS = (0x10C4, 0x1A86)   # Silicon Labs CP210x and WCH CH340 bridges, as on Magicians


class DobotTimeout(NotConnectedError):
    """The arm stopped answering (no valid reply within the timeout)."""


def find_dobot_port() -> str:
    """The serial port of the first USB bridge a Magician uses, or NotConnectedError."""
    from serial.tools import list_ports

    found = [p.device for p in list_ports.comports() if p.vid in _USB_VIDS]
    if not found:
        raise NotConnectedError("no Dobot found on any USB serial port (looked for CP210x/CH340 bridges); "
                                "plug it in and power it on, or pass port=")
    return found[0]


@register_driver("dobot")
class DobotDriver(ArmDriver):
    """A Dobot Magician behind :class:`ArmDriver`.

    Args:
        arm: the arm model (limits, speeds, tool).
        tool: tool name of the arm model.
        port: serial device (``/dev/ttyUSB0``, ``COM3``, a pty); None = search by USB id.
        timeout: seconds to wait for any one reply.
        speed_ratio: fraction of the model's joint speeds the arm is set to (0..1].
        move_margin: seconds added to twice a move's nominal duration before it times out.
        poll: seconds between queue-index / alarm polls while waiting.
        joint_sign, joint_zero_deg: Dobot angle = sign * ours (deg) + zero.
    """

    def __init__(self, arm: ArmModel, tool: Optional[str] = None, port: Optional[str] = None,
                 timeout: float = 0.5, speed_ratio: float = 0.5, move_margin: float = 2.0, poll: float = 0.02,
                 joint_sign: Sequence[float] = (1, 1, 1, 1), joint_zero_deg: Sequence[float] = (0, 0, 0, 0),
                 acceleration_deg: float = 200.0) -> None:
        super().__init__(arm, tool)
        if not (timeout > 0 and 0 < speed_ratio <= 1 and move_margin >= 0 and poll > 0):
            raise ConfigError(f"dobot driver: need timeout > 0, 0 < speed_ratio <= 1, move_margin >= 0, poll > 0; "
                              f"got {timeout}, {speed_ratio}, {move_margin}, {poll}")
        self.port = port
        self.timeout, self.speed_ratio, self.move_margin, self.poll = timeout, speed_ratio, move_margin, poll
        self.sign = np.asarray(joint_sign, np.float64)
        self.zero = np.asarray(joint_zero_deg, np.float64)
        if self.sign.shape != (4,) or not np.all(np.abs(self.sign) == 1) or self.zero.shape != (4,):
            raise ConfigError("dobot driver: joint_sign needs four of +-1 and joint_zero_deg four angles")
        self.acceleration = float(acceleration_deg)
        self.startup_alarms: list[str] = []
        self._ser = None
        self._parser = P.FrameParser()
        self._lock = threading.RLock()
        self._last_q = np.asarray(arm.home, np.float64)
        self._pending_s = 0.0   # expected seconds of motions queued without a wait
        self._halted = ""           # why the queue is stopped, until clear_alarms() restarts it

    # -- angles at the edge ---------------------------------------------------------------
    def to_dobot(self, q) -> np.ndarray:
        return self.sign * np.degrees(np.asarray(q, np.float64)) + self.zero

    def from_dobot(self, deg) -> np.ndarray:
        return np.radians((np.asarray(deg, np.float64) - self.zero) * self.sign)

    # -- bytes ----------------------------------------------------------------------------
    def _lost(self, what: str, exc: BaseException) -> NotConnectedError:
        self._connected = False
        ser, self._ser = self._ser, None
        try:
            if ser is not None:
                ser.close()
        except Exception:
            pass
        return NotConnectedError(f"lost the Dobot on {self.port} during {what}: {exc}; check the USB cable and "
                                 "the power switch, then connect() again")

    def _exchange(self, cmd_id: int, ctrl: int, params: bytes, what: str) -> bytes:
        """Send one frame, return the parameters of its reply (same id) within the timeout."""
        import serial

        if self._ser is None:
            raise NotConnectedError(f"dobot arm is not connected (during {what}): call connect() first")
        with self._lock:
            try:
                self._ser.reset_input_buffer()
                self._parser = P.FrameParser()
                self._ser.write(P.encode(cmd_id, ctrl, params))
                deadline = time.monotonic() + self.timeout
                while time.monotonic() < deadline:
                    data = self._ser.read(max(1, self._ser.in_waiting))
                    for f in self._parser.feed(data) if data else ():
                        if f.id == cmd_id:
                            return f.params
            except (serial.SerialException, OSError) as exc:
                raise self._lost(what, exc) from None
        why = "; ".join(self._parser.errors[-3:]) or (
            f"{self._parser.pending()} byte(s) of an unfinished frame" if self._parser.pending() else "nothing came back")
        raise DobotTimeout(f"no valid reply from the Dobot on {self.port} to {what} within {self.timeout:g} s ({why})")

    def _give_up(self, exc: DobotTimeout) -> DobotTimeout:
        """After a failed exchange: stop the arm (best effort), close the port, mark the
        driver disconnected, and hand back ``exc`` (its message saying so) to raise."""
        self._emergency_stop()
        self._disconnect()
        self._connected = False
        return DobotTimeout(f"{exc}; a stop was sent and the driver disconnected: check the cable, then connect() again")

    def _read(self, name: str, what: str, retries: int = 1) -> bytes:
        """An idempotent read, retried once after a lost or garbled reply."""
        for k in range(retries + 1):
            try:
                return self._exchange(P.CMD[name], 0, b"", what)
            except DobotTimeout as exc:
                if k == retries:
                    raise self._give_up(exc) from None
        raise AssertionError("unreachable")

    def _write(self, name: str, params: bytes = b"", what: Optional[str] = None) -> None:
        try:
            self._exchange(P.CMD[name], P.CTRL_RW, params, what or name)
        except DobotTimeout as exc:
            raise self._give_up(exc) from None

    def _queue(self, name: str, params: bytes, what: str) -> int:
        if self._halted:
            raise ArmAlarm(f"the Dobot was stopped ({self._halted}); call clear_alarms() to resume before {what}")
        try:
            reply = self._exchange(P.CMD[name], P.CTRL_RW | P.CTRL_QUEUED, params, what)
        except DobotTimeout as exc:
            raise self._give_up(exc) from None
        if len(reply) != 8:
            raise self._give_up(DobotTimeout(f"the Dobot answered {what} with {len(reply)} bytes instead of its "
                                             "8-byte queue index"))
        return struct.unpack("<Q", reply)[0]

    # -- lifecycle ------------------------------------------------------------------------
    def _connect(self) -> None:
        import serial

        self.port = self.port or find_dobot_port()
        try:
            self._ser = serial.serial_for_url(self.port, baudrate=115200, bytesize=8, parity="N", stopbits=1,
                                              timeout=min(0.02, self.timeout), write_timeout=self.timeout)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise NotConnectedError(f"cannot open the Dobot's port {self.port}: {exc} (is it plugged in, and may "
                                    "this user open it, e.g. in the dialout group?)") from None
        try:
            self._write("queue_force_stop", what="connect (force stop)")
            self._write("queue_clear", what="connect (clear the queue)")
            v = [math.degrees(j.speed) * self.speed_ratio for j in self.arm.joints]
            self._write("ptp_joint_params", P.pack("ptp_joint_params", *v, *[self.acceleration] * 4))
            self._write("ptp_common_params", P.pack("ptp_common_params", 100.0, 100.0))
            self._write("end_effector_params", P.pack("end_effector_params", self.arm.tool(self.tool).forward * 1000,
                                                      0.0, 0.0))
            self.startup_alarms = self._alarm_names()
            if self.startup_alarms:
                self._write("alarms", what="connect (clear old alarms)")
            self._write("queue_start", what="connect (start the queue)")
            self._halted = ""
            self._last_q = self._joints()
        except BaseException:
            ser, self._ser = self._ser, None
            if ser is not None:
                ser.close()
            raise

    def _disconnect(self) -> None:
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except Exception:
                pass

    # -- waiting -----------------------------------------------------------------------------
    def _fail(self, exc: Exception) -> Exception:
        """Stop the arm (best effort) and hand back ``exc`` to raise."""
        self._halted = self._halted or str(exc).split(";")[0]
        self._pending_s = 0.0   # the stop clears the queue
        self._emergency_stop()
        return exc

    def _alarm_names(self) -> list[str]:
        return [P.alarm_name(c) for c in P.decode_alarms(self._read("alarms", "reading the alarms"))]

    def _wait(self, index: int, seconds: float, what: str) -> None:
        deadline = time.monotonic() + seconds
        current = None
        while True:
            current = struct.unpack("<Q", self._read("queue_index", f"{what}: queue index"))[0]
            if current >= index:
                return
            alarms = self._alarm_names()
            if alarms:
                raise self._fail(ArmAlarm(f"Dobot alarm during {what}: {', '.join(alarms)}; the arm was stopped and "
                                          "its queue cleared (fix the cause, then clear_alarms())"))
            if time.monotonic() > deadline:
                raise self._fail(ArmAlarm(f"{what} did not finish within {seconds:.1f} s (queue index {current}, "
                                          f"waiting for {index}); the arm was stopped"))
            time.sleep(self.poll)

    def _move_time(self, q) -> float:
        return 2.0 * joint_time(self.arm, self._last_q, q) / self.speed_ratio + self.move_margin

    # -- hooks ----------------------------------------------------------------------------
    def _ptp(self, mode: str, q: np.ndarray, wait: bool) -> None:
        d = self.to_dobot(q)
        what = f"{mode} to J = ({', '.join(f'{v:.1f}' for v in d)}) deg"
        idx = self._queue("ptp", P.pack("ptp", P.PTP_MODE[mode], *d), what)
        # a wait covers every motion queued before it without waiting (wait=False) too
        self._pending_s += self._move_time(q)
        if wait:
            self._wait(idx, self._pending_s, what)
            self._pending_s = 0.0
        self._last_q = np.asarray(q, np.float64)

    def _move_joints(self, q: np.ndarray, wait: bool) -> None:
        self._ptp("movj_angle", q, wait)

    def _move_linear(self, q: np.ndarray, wait: bool) -> None:
        self._ptp("movl_angle", q, wait)

    def _set_suction(self, on: bool) -> None:
        self._queued_switch("suction", on, f"suction {'on' if on else 'off'}")

    def _set_gripper(self, closed: bool) -> None:
        self._queued_switch("gripper", closed, f"gripper {'closed' if closed else 'open'}")

    def _queued_switch(self, name: str, on: bool, what: str) -> None:
        """A queued switch runs after the motions queued before it: its wait covers them."""
        idx = self._queue(name, P.pack(name, 1, int(on)), what)
        self._wait(idx, self._pending_s + self.move_margin + 1.0, what)
        self._pending_s = 0.0

    def dobot_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The arm's own report: (x, y, z, r) in mm/deg (origin at the shoulder) and J1..J4 in degrees."""
        self._require()
        v = P.unpack("get_pose", self._pose_bytes())
        return np.asarray(v[:4]), np.asarray(v[4:])

    def _pose_bytes(self) -> bytes:
        for k in range(2):
            data = self._read("get_pose", "reading the pose")
            if len(data) == struct.calcsize(P.LAYOUT["get_pose"]):
                return data
        raise self._give_up(DobotTimeout(f"the Dobot answered the pose request with {len(data)} bytes instead of 32"))

    def _joints(self) -> np.ndarray:
        q = self.from_dobot(P.unpack("get_pose", self._pose_bytes())[4:])
        self._last_q = q
        return q

    def _alarms(self) -> list[str]:
        return self._alarm_names()

    def _clear_alarms(self) -> None:
        """Clear the alarms and, after a stop, clear and restart the queue."""
        self._write("alarms", what="clearing the alarms")
        if self._halted:
            self._write("queue_clear", what="clearing the queue")
            self._write("queue_start", what="restarting the queue")
            self._halted = ""

    def homing(self, timeout: float = 40.0) -> None:
        """Run the arm's homing procedure (id 31: it drives to its switches and resets its encoders)."""
        self._require()
        self._wait(self._queue("home", P.pack("home", 0), "homing"), timeout, "homing")
        self._last_q = self._joints()

    def _emergency_stop(self) -> None:
        """Force stop the queue, suction off (immediate, not queued), clear the queue.
        Best effort: a dead port is reported by marking the driver disconnected."""
        import serial

        ser = self._ser
        if ser is None:
            return
        self._halted = self._halted or "emergency stop"
        with self._lock:
            try:
                for cmd_id, ctrl, params in ((P.CMD["queue_force_stop"], P.CTRL_RW, b""),
                                             (P.CMD["suction"], P.CTRL_RW, P.pack("suction", 1, 0)),
                                             (P.CMD["queue_clear"], P.CTRL_RW, b"")):
                    ser.write(P.encode(cmd_id, ctrl, params))
                ser.flush()
            except (serial.SerialException, OSError) as exc:
                self._lost("the emergency stop", exc)
