"""Kinematics of a Dobot Magician class 4-DOF arm: forward, analytic inverse, limits.

Joint angles ``q = (base, rear_arm, forearm, wrist)`` in radians. The base turns about the
vertical z axis of the base frame (x forward, y left, z up; origin on the table under the
base axis). The rear arm hinges at the shoulder, ``shoulder_height`` above the origin; its
angle is measured from the vertical (0 = upright, positive leans forward). The forearm's
angle is measured from the horizontal (0 = level, positive points down); a parallelogram
keeps the tool flange vertical, so the tool only ever turns about a vertical axis, by
``base + wrist``. With ``r`` the radial distance of the forearm's end from the base axis
and ``z`` its height::

    r = L1 sin(rear) + L2 cos(fore)
    z = H + L1 cos(rear) - L2 sin(fore)

and the tool point lies ``tool.forward`` further out radially and ``tool.down`` below.

An unreachable target raises :class:`~rapnet.errors.UnreachableError` naming the limit it
breaks; nothing is clipped.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional

import numpy as np

from rapnet.config_build import config_errors
from rapnet.errors import ConfigError, UnreachableError
from rapnet.io.yamlfile import read_yaml_mapping

__all__ = ["JOINTS", "Tool", "Joint", "ArmModel", "load_arm", "default_arm_path", "fk", "fk_marker", "ik",
           "check_joints", "wrap_yaw", "joint_time", "link_points", "distance_to_links"]

JOINTS = ("base", "rear_arm", "forearm", "wrist")
_CONFIGS = Path(__file__).resolve().parent.parent / "configs" / "arm"


@dataclass(frozen=True)
class Tool:
    """A tool point relative to the forearm's end: radial ``forward`` and ``down``, metres.

    ``marker`` is the centre of a calibration sphere fixed to the tool (hand-eye, see
    :mod:`rapnet.arm.handeye`) in the tool frame (x radial at zero wrist, z up), metres,
    and ``marker_radius`` its radius; None when the tool carries no marker.
    """

    forward: float
    down: float = 0.0
    marker: Optional[tuple[float, float, float]] = None
    marker_radius: float = 0.0

    def __post_init__(self) -> None:
        if self.marker is not None:
            m = tuple(float(v) for v in self.marker)
            if len(m) != 3 or not all(math.isfinite(v) for v in m):
                raise ConfigError(f"tool marker: expected 3 finite offsets, got {self.marker!r}")
            object.__setattr__(self, "marker", m)
            if not (math.isfinite(self.marker_radius) and 0.0 < self.marker_radius < 0.05):
                raise ConfigError(f"tool marker: diameter must be 0..100 mm, got {2000 * self.marker_radius:.1f} mm")


@dataclass(frozen=True)
class Joint:
    """A joint's range ``[lo, hi]`` (radians) and top speed (radians per second)."""

    name: str
    lo: float
    hi: float
    speed: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo < self.hi):
            raise ConfigError(f"joint {self.name}: range must be finite with min < max, got [{self.lo}, {self.hi}]")
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise ConfigError(f"joint {self.name}: speed must be > 0, got {self.speed}")


@dataclass(frozen=True)
class ArmModel:
    """Geometry and limits of the arm (metres, radians). Build it with :func:`load_arm`."""

    name: str
    rear_arm: float
    forearm: float
    shoulder_height: float
    joints: tuple[Joint, Joint, Joint, Joint]
    tools: Mapping[str, Tool]
    default_tool: str
    coupled: Optional[tuple[float, float]] = None   # (forearm - rear arm) range, radians
    home: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for k in ("rear_arm", "forearm", "shoulder_height"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"arm {self.name}: {k} must be > 0 metres, got {v}")
        if self.default_tool not in self.tools:
            raise ConfigError(f"arm {self.name}: default_tool {self.default_tool!r} is not one of {sorted(self.tools)}")
        if self.coupled is not None and not self.coupled[0] < self.coupled[1]:
            raise ConfigError(f"arm {self.name}: forearm_minus_rear_arm needs min < max, got {self.coupled}")
        check_joints(self, self.home, what="home pose")

    def tool(self, name: Optional[str] = None) -> Tool:
        name = name or self.default_tool
        if name not in self.tools:
            raise ConfigError(f"arm {self.name} has no tool {name!r}; it has {sorted(self.tools)}")
        return self.tools[name]

    @property
    def speeds(self) -> np.ndarray:
        return np.array([j.speed for j in self.joints])


def default_arm_path() -> Path:
    return _CONFIGS / "dobot_magician.yaml"


def _pair(v, where: str) -> tuple[float, float]:
    if not (isinstance(v, (list, tuple)) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
        raise ConfigError(f"{where}: expected [min, max] numbers, got {v!r}")
    return float(v[0]), float(v[1])


def load_arm(path: str | os.PathLike | None = None) -> ArmModel:
    """Read an arm config (mm, degrees) into an :class:`ArmModel` (metres, radians).

    Raises:
        ConfigError: missing file, unknown or missing keys, bad values.
    """
    p = Path(path) if path is not None else default_arm_path()
    if not p.is_file():
        raise ConfigError(f"arm config {p} not found")
    raw = read_yaml_mapping(p, ConfigError, "an arm config mapping")
    allowed = {"name", "rear_arm_mm", "forearm_mm", "shoulder_height_mm", "joints", "forearm_minus_rear_arm",
               "tools", "default_tool", "home_deg"}
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ConfigError(f"{p}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}")
    with config_errors(str(p)):
        jraw = raw["joints"]
        if not isinstance(jraw, Mapping) or sorted(jraw) != sorted(JOINTS):
            raise ConfigError(f"{p}: joints must name exactly {', '.join(JOINTS)}")
        joints = []
        for n in JOINTS:
            j = jraw[n]
            if not isinstance(j, Mapping) or set(j) != {"range", "speed"}:
                raise ConfigError(f"{p}: joints.{n} needs exactly range and speed")
            lo, hi = _pair(j["range"], f"{p}: joints.{n}.range")
            joints.append(Joint(n, math.radians(lo), math.radians(hi), math.radians(float(j["speed"]))))
        tools = {}
        for n, t in dict(raw["tools"]).items():
            keys = {"forward_mm", "down_mm", "marker_mm", "marker_diameter_mm"}
            if not isinstance(t, Mapping) or not set(t) <= keys or "forward_mm" not in t:
                raise ConfigError(f"{p}: tools.{n} needs forward_mm (and optionally down_mm, "
                                  "marker_mm with marker_diameter_mm)")
            marker = t.get("marker_mm")
            if marker is not None:
                if not (isinstance(marker, list) and len(marker) == 3) or "marker_diameter_mm" not in t:
                    raise ConfigError(f"{p}: tools.{n}.marker_mm needs 3 numbers [x, y, z] (tool frame, mm) "
                                      "and marker_diameter_mm beside it")
                marker = tuple(float(v) / 1000.0 for v in marker)
            tools[str(n)] = Tool(float(t["forward_mm"]) / 1000.0, float(t.get("down_mm", 0.0)) / 1000.0,
                                 marker, float(t.get("marker_diameter_mm", 0.0)) / 2000.0)
        coupled = raw.get("forearm_minus_rear_arm")
        if coupled is not None:
            coupled = tuple(math.radians(v) for v in _pair(coupled, f"{p}: forearm_minus_rear_arm"))
        home = raw.get("home_deg", [0.0, 0.0, 0.0, 0.0])
        if not (isinstance(home, list) and len(home) == 4):
            raise ConfigError(f"{p}: home_deg must list 4 angles")
        return ArmModel(
            name=str(raw.get("name", p.stem)), rear_arm=float(raw["rear_arm_mm"]) / 1000.0,
            forearm=float(raw["forearm_mm"]) / 1000.0, shoulder_height=float(raw["shoulder_height_mm"]) / 1000.0,
            joints=tuple(joints), tools=tools, default_tool=str(raw.get("default_tool", next(iter(tools), ""))),
            coupled=coupled, home=tuple(math.radians(float(v)) for v in home))


def check_joints(arm: ArmModel, q, what: str = "joint target") -> np.ndarray:
    """``q`` as a float array, after checking every joint range and the coupled limit.

    Raises:
        UnreachableError: naming the first limit ``q`` breaks (a NaN breaks every limit).
    """
    q = np.asarray(q, dtype=np.float64).reshape(-1)
    if q.shape != (4,):
        raise UnreachableError(f"{what}: expected 4 joint angles ({', '.join(JOINTS)}), got {q.shape[0]}")
    for j, v in zip(arm.joints, q):
        if not (j.lo - 1e-9 <= v <= j.hi + 1e-9):
            raise UnreachableError(
                f"{what}: {j.name} would need {math.degrees(v):.2f} deg, its limit is "
                f"{math.degrees(j.lo):.1f}..{math.degrees(j.hi):.1f} deg")
    if arm.coupled is not None:
        c = q[2] - q[1]
        if not (arm.coupled[0] - 1e-9 <= c <= arm.coupled[1] + 1e-9):
            raise UnreachableError(
                f"{what}: forearm - rear arm would be {math.degrees(c):.2f} deg, the coupled limit is "
                f"{math.degrees(arm.coupled[0]):.1f}..{math.degrees(arm.coupled[1]):.1f} deg")
    return q


def fk(arm: ArmModel, q, tool: Optional[str] = None) -> tuple[np.ndarray, float]:
    """Tool point (3,) in the base frame (metres) and tool yaw (radians) for joints ``q``.

    Does not check limits (FK of any angles is defined); see :func:`check_joints`.
    """
    b, rear, fore, wrist = (float(v) for v in np.asarray(q, dtype=np.float64).reshape(4))
    t = arm.tool(tool)
    r = arm.rear_arm * math.sin(rear) + arm.forearm * math.cos(fore) + t.forward
    z = arm.shoulder_height + arm.rear_arm * math.cos(rear) - arm.forearm * math.sin(fore) - t.down
    return np.array([r * math.cos(b), r * math.sin(b), z]), wrap_yaw(b + wrist)


def fk_marker(arm: ArmModel, q, tool: Optional[str] = None) -> np.ndarray:
    """Centre (3,) of the tool's calibration marker in the base frame, metres, at joints ``q``.

    Raises:
        ConfigError: the tool has no marker (``marker_mm`` in its arm config entry).
    """
    t = arm.tool(tool)
    if t.marker is None:
        raise ConfigError(f"arm {arm.name}: tool {tool or arm.default_tool!r} has no marker; give it "
                          "marker_mm and marker_diameter_mm in the arm config")
    p, yaw = fk(arm, q, tool=tool)
    c, s = math.cos(yaw), math.sin(yaw)
    m = t.marker
    return p + np.array([c * m[0] - s * m[1], s * m[0] + c * m[1], m[2]])


def wrap_yaw(a: float) -> float:
    """An angle wrapped to (-pi, pi]."""
    a = math.fmod(float(a) + math.pi, 2 * math.pi)
    if a <= 0:
        a += 2 * math.pi
    return a - math.pi


def _wrist_for(arm: ArmModel, base: float, yaw: float, period: Optional[float]) -> float:
    """The wrist angle that turns the tool to ``yaw`` (or to yaw + k*period) within limits."""
    j = arm.joints[3]
    w0 = wrap_yaw(yaw - base)
    if period is None:
        cands = [w0 + k * 2 * math.pi for k in (-1, 0, 1)]
    else:
        cands = [w0 + k * period for k in range(-int(math.ceil(2 * math.pi / period)) - 1,
                                                 int(math.ceil(2 * math.pi / period)) + 2)]
    ok = [w for w in cands if j.lo - 1e-9 <= w <= j.hi + 1e-9]
    if not ok:
        raise UnreachableError(
            f"tool yaw {math.degrees(yaw):.1f} deg needs the wrist at {math.degrees(w0):.1f} deg, "
            f"outside its limit {math.degrees(j.lo):.1f}..{math.degrees(j.hi):.1f} deg")
    return min(ok, key=abs)


def ik(arm: ArmModel, position, yaw: float = 0.0, tool: Optional[str] = None,
       yaw_period: Optional[float] = None) -> np.ndarray:
    """Joint angles (4,) that put the tool point at ``position`` (base frame, metres) with
    tool yaw ``yaw`` (radians), within every limit.

    Of the two elbow branches, the one the limits allow is returned (the elbow-up branch
    when both are). ``yaw_period`` (e.g. pi for a brick, pi/2 for a square one) lets the
    wrist take any equivalent yaw, the one nearest zero wrist angle.

    Raises:
        UnreachableError: the point is beyond the arm's reach or too close to it, lies
            behind the base's range, or every branch breaks a joint or coupled limit (the
            message names the limit).
    """
    p = np.asarray(position, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)) or not math.isfinite(float(yaw)):
        raise UnreachableError(f"target must be 3 finite coordinates and a finite yaw, got {position!r}, {yaw!r}")
    t = arm.tool(tool)
    rho = math.hypot(p[0], p[1])
    if rho < 1e-9:
        raise UnreachableError("target lies on the base axis: the base angle is undefined there")
    base = math.atan2(p[1], p[0])
    jb = arm.joints[0]
    if not (jb.lo - 1e-9 <= base <= jb.hi + 1e-9):
        raise UnreachableError(f"target bearing {math.degrees(base):.1f} deg is outside the base limit "
                               f"{math.degrees(jb.lo):.1f}..{math.degrees(jb.hi):.1f} deg")
    a = rho - t.forward                   # forearm end, radial
    bz = p[2] + t.down - arm.shoulder_height
    L1, L2 = arm.rear_arm, arm.forearm
    d = math.hypot(a, bz)
    if d > L1 + L2 + 1e-12 or d < abs(L1 - L2) - 1e-12:
        raise UnreachableError(
            f"target is {d * 1000:.1f} mm from the shoulder; the arm reaches "
            f"{abs(L1 - L2) * 1000:.1f}..{(L1 + L2) * 1000:.1f} mm")
    c = max(-1.0, min(1.0, (d * d - L1 * L1 - L2 * L2) / (2 * L1 * L2)))
    alpha = math.atan2(bz, a)
    wrist = _wrist_for(arm, base, float(yaw), yaw_period)
    errors = []
    for delta in (-math.acos(c), math.acos(c)):   # elbow up first
        th1 = alpha - math.atan2(L2 * math.sin(delta), L1 + L2 * math.cos(delta))
        q = np.array([base, wrap_yaw(math.pi / 2 - th1), wrap_yaw(-(th1 + delta)), wrist])
        try:
            return check_joints(arm, q, what="IK solution")
        except UnreachableError as exc:
            errors.append(str(exc))
    raise UnreachableError(f"target ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m: no elbow branch within the limits: "
                           + "; ".join(errors))


def joint_time(arm: ArmModel, q_from, q_to) -> float:
    """Seconds for a joint move at top speed (all joints together: the slowest one sets it)."""
    dq = np.abs(np.asarray(q_to, np.float64) - np.asarray(q_from, np.float64))
    return float(np.max(dq / arm.speeds))


def link_points(arm: ArmModel, q, tool: Optional[str] = None) -> np.ndarray:
    """The arm's skeleton in the base frame (5, 3), metres: base foot, shoulder, elbow,
    forearm end (wrist) and tool point; consecutive points are the links. Used to tell
    the arm's own pixels from what it looks at (self-filtering)."""
    b, rear, fore, _ = (float(v) for v in np.asarray(q, dtype=np.float64).reshape(4))
    t = arm.tool(tool)
    u = np.array([math.cos(b), math.sin(b), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    shoulder = arm.shoulder_height * z
    elbow = shoulder + arm.rear_arm * (math.sin(rear) * u + math.cos(rear) * z)
    wrist = elbow + arm.forearm * (math.cos(fore) * u - math.sin(fore) * z)
    tip = wrist + t.forward * u - t.down * z
    return np.stack([np.zeros(3), shoulder, elbow, wrist, tip])


def distance_to_links(points: np.ndarray, links: np.ndarray) -> np.ndarray:
    """Distance (N,) of each point (N, 3) to the nearest segment of the polyline ``links``."""
    p = np.asarray(points, np.float64).reshape(-1, 3)
    best = np.full(len(p), np.inf)
    for a, c in zip(links[:-1], links[1:]):
        ab = c - a
        s = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (a + s[:, None] * ab), axis=1))
    return best
