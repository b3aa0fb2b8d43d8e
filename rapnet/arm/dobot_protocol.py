"""The Dobot Magician serial protocol: frames, command ids, parameter layouts, alarms.

A frame is ``AA AA | len | id | ctrl | params | checksum`` with ``len = 2 + len(params)``,
``ctrl`` bit 0 = write (rw) and bit 1 = queued, and
``checksum = (-(id + ctrl + sum(params))) mod 256``; parameters are packed little-endian.
The arm answers every frame with a frame of the same id: a read with its data, a queued
command with its queue index (uint64), any other write with no parameters.

The driver (:mod:`rapnet.arm.dobot`) and the emulator (:mod:`rapnet.arm.dobot_emulator`)
share this module, so both speak exactly the same bytes; :class:`FrameParser` is the one
reader: it resynchronises on ``AA AA``, checks length and checksum, and counts (and
describes) everything it had to throw away.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

__all__ = ["Frame", "FrameParser", "encode", "checksum", "CMD", "PTP_MODE", "LAYOUT", "ALARMS", "alarm_name",
           "decode_alarms", "encode_alarms", "CTRL_RW", "CTRL_QUEUED", "ALARM_BYTES"]

HEADER = b"\xaa\xaa"
CTRL_RW = 0x01
CTRL_QUEUED = 0x02
ALARM_BYTES = 16          # 128 alarm bits, as the Magician reports them

CMD = {
    "get_pose": 10, "alarms": 20, "home": 31, "end_effector_params": 60, "suction": 62, "gripper": 63,
    "ptp_joint_params": 80, "ptp_coordinate_params": 81, "ptp_jump_params": 82, "ptp_common_params": 83,
    "ptp": 84, "queue_start": 240, "queue_stop": 241, "queue_force_stop": 242, "queue_clear": 245,
    "queue_index": 246, "queue_left_space": 247,
}
CMD_NAME = {v: k for k, v in CMD.items()}

PTP_MODE = {"jump_xyz": 0, "movj_xyz": 1, "movl_xyz": 2, "jump_angle": 3, "movj_angle": 4, "movl_angle": 5}

# struct layouts of the parameters a command carries when written (or a read returns)
LAYOUT = {
    "get_pose": "<8f",                 # x, y, z, r (mm, deg; origin at the shoulder), j1..j4 (deg)
    "home": "<I",                      # reserved
    "end_effector_params": "<3f",      # x, y, z bias, mm
    "suction": "<BB",                  # control enabled, sucking
    "gripper": "<BB",                  # control enabled, closed
    "ptp_joint_params": "<8f",         # velocity j1..j4 (deg/s), acceleration j1..j4 (deg/s^2)
    "ptp_coordinate_params": "<4f",
    "ptp_jump_params": "<2f",
    "ptp_common_params": "<2f",        # velocity ratio, acceleration ratio (percent)
    "ptp": "<B4f",                     # mode, then x y z r or j1..j4
    "queue_index": "<Q",
    "queue_left_space": "<I",
}

ALARMS = {
    0x00: "reset", 0x01: "undefined instruction", 0x02: "file system", 0x03: "MCU-FPGA communication",
    0x04: "angle sensor", 0x10: "plan: inverse kinematics singularity", 0x11: "plan: inverse kinematics failed",
    0x12: "plan: inverse kinematics limit", 0x13: "plan: data repeated", 0x14: "plan: arc parameters",
    0x15: "plan: jump parameters", 0x20: "move: inverse kinematics singularity",
    0x21: "move: inverse kinematics failed", 0x22: "move: inverse kinematics limit",
    0x30: "overspeed J1", 0x31: "overspeed J2", 0x32: "overspeed J3", 0x33: "overspeed J4",
    0x40: "limit J1 positive", 0x41: "limit J1 negative", 0x42: "limit J2 positive", 0x43: "limit J2 negative",
    0x44: "limit J3 positive", 0x45: "limit J3 negative", 0x46: "limit J4 positive", 0x47: "limit J4 negative",
    0x48: "limit J2+J3 positive", 0x49: "limit J2+J3 negative",
    0x50: "lost steps J1", 0x51: "lost steps J2", 0x52: "lost steps J3", 0x53: "lost steps J4",
}


def alarm_name(code: int) -> str:
    return f"0x{code:02X} {ALARMS.get(code, 'alarm')}"


def decode_alarms(data: bytes) -> list[int]:
    """Alarm codes set in a bitfield (code = byte * 8 + bit)."""
    return [i * 8 + b for i, byte in enumerate(data) for b in range(8) if byte >> b & 1]


def encode_alarms(codes, nbytes: int = ALARM_BYTES) -> bytes:
    out = bytearray(nbytes)
    for c in codes:
        out[c // 8] |= 1 << (c % 8)
    return bytes(out)


def checksum(cmd_id: int, ctrl: int, params: bytes) -> int:
    return (-(cmd_id + ctrl + sum(params))) & 0xFF


def encode(cmd_id: int, ctrl: int = 0, params: bytes = b"") -> bytes:
    """One frame's bytes."""
    params = bytes(params)
    if not (0 <= cmd_id <= 255 and 0 <= ctrl <= 255) or len(params) > 253:
        raise ValueError(f"cannot frame id {cmd_id}, ctrl {ctrl} with {len(params)} parameter bytes")
    return HEADER + bytes([2 + len(params), cmd_id, ctrl]) + params + bytes([checksum(cmd_id, ctrl, params)])


@dataclass(frozen=True)
class Frame:
    id: int
    ctrl: int
    params: bytes = b""

    @property
    def rw(self) -> bool:
        return bool(self.ctrl & CTRL_RW)

    @property
    def queued(self) -> bool:
        return bool(self.ctrl & CTRL_QUEUED)

    @property
    def name(self) -> str:
        return CMD_NAME.get(self.id, f"id {self.id}")

    def bytes(self) -> bytes:
        return encode(self.id, self.ctrl, self.params)


class FrameParser:
    """Incremental frame reader: ``feed(bytes)`` returns the complete, verified frames.

    Bytes before a header, frames with a length below 2 or a wrong checksum are dropped
    (the reader then looks for the next ``AA AA`` one byte further on); each drop is
    described in ``errors``. A partial frame waits for the rest.
    """

    def __init__(self) -> None:
        self.buf = bytearray()
        self.errors: list[str] = []

    def feed(self, data: bytes) -> list[Frame]:
        self.buf += data
        out = []
        while True:
            k = self.buf.find(HEADER)
            if k < 0:
                keep = 1 if self.buf[-1:] == b"\xaa" else 0
                if len(self.buf) > keep:
                    self._drop(len(self.buf) - keep, "bytes outside any frame")
                return out
            if k > 0:
                self._drop(k, "bytes before a frame header")
            if len(self.buf) < 3:
                return out
            n = self.buf[2]
            if n < 2:
                self._drop(2, f"frame length {n} < 2")
                continue
            if len(self.buf) < 3 + n + 1:
                return out
            cmd_id, ctrl = self.buf[3], self.buf[4]
            params = bytes(self.buf[5:3 + n])
            got = self.buf[3 + n]
            if got != checksum(cmd_id, ctrl, params):
                self._drop(1, f"bad checksum for id {cmd_id} (got 0x{got:02X}, expected "
                              f"0x{checksum(cmd_id, ctrl, params):02X})")
                continue
            del self.buf[:3 + n + 1]
            out.append(Frame(cmd_id, ctrl, params))

    def pending(self) -> int:
        return len(self.buf)

    def _drop(self, n: int, why: str) -> None:
        self.errors.append(f"{why}: dropped {self.buf[:n].hex(' ')}")
        del self.buf[:n]


def pack(name: str, *values) -> bytes:
    return struct.pack(LAYOUT[name], *values)


def unpack(name: str, data: bytes) -> tuple:
    """Unpack a command's parameters; ``struct.error`` when the length is wrong."""
    return struct.unpack(LAYOUT[name], data)


__all__ += ["pack", "unpack", "CMD_NAME", "HEADER"]
