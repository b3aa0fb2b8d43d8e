"""Pick-and-place planning: from located bricks to checked joint waypoints, and running them.

For each brick (a :class:`PickTarget`, base frame, metres/radians) the plan is::

    over      joint   above the brick at the transfer height (cell.safe_height)
    approach  linear  cell.approach above the brick's top face, then suction on
    grasp     linear  down onto the top face's centre and ``press_mm`` past it (the cup's
                      bellows give): a cup already sucking takes the brick on contact, so
                      a top face estimated a few millimetres too high still gets picked
    lift      linear  back to the approach height
    up        linear  back to the transfer height
    transfer  joint   over the brick's drop point in its bin (cell.bin_for(label)) at the
                      transfer height, turning the brick's long side along the bin's longer side
    place     linear  down to cell.place_height above the bin floor, then suction off
    retreat   linear  back to the transfer height

Bricks released over one point of a bin stack into a tower that topples over the bin's wall
(five or six small bricks in a 70 mm bin do). Each bin's drop points (:func:`drop_points`) are a
grid over its floor, as far apart as the brick's footprint allows with ``DROP_CLEARANCE_M`` to
the walls; the k-th brick planned into a bin (counting ``filled``, the bricks already in it)
takes point k of the grid, cycling. A drop point the arm cannot reach falls back to the centre.

Every waypoint, and every point of every straight segment (``linear_step`` apart), is
solved by IK and so checked against every limit before the first motion: a pick with one
unreachable point is refused whole (or the planning raises, with ``strict=True``). Joint
moves need no sampling: the limits form a convex set in joint space (a box, cut by the
linear coupled limit), so a straight joint path between two allowed poses stays allowed.

Bricks are picked highest first (tops within one ``height_tier`` count as equal), and of
equal height the least covered first. The cycle time is estimated from the joints' top
speeds (:func:`rapnet.arm.kinematics.joint_time`, scaled by ``speed_ratio``; straight
segments as the sum over their samples) plus a dwell per suction switch: a lower bound,
as acceleration is not modelled.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from rapnet.arm.cell import Bin, Cell
from rapnet.arm.kinematics import ik, joint_time
from rapnet.bricks import PITCH_M, studs
from rapnet.config_build import build_dataclass
from rapnet.errors import ConfigError, RapnetError, UnreachableError, ValueRangeError
from rapnet.io.yamlfile import read_yaml_mapping

__all__ = ["PickTarget", "from_target", "PlannerConfig", "load_planner_config", "Waypoint", "PickPlan", "Plan",
           "plan_picks", "drop_points", "DROP_CLEARANCE_M", "ExecutionReport", "execute", "format_plan", "targets_from_records"]

_CONFIGS = Path(__file__).resolve().parent.parent / "configs" / "arm"


@dataclass(frozen=True)
class PickTarget:
    """A brick to pick.

    Attributes:
        centre: (3,) top-face centre in the base frame, metres.
        yaw: yaw of its long side about the base z axis, radians.
        label: class ``'colour/size'`` (picks the bin).
        yaw_period: the brick looks the same turned by this (pi; pi/2 for a square one).
        coverage: fraction of the top face hidden (0 = free, 1 = fully covered).
        top_height: height of the top face (m) for the pick order; None = ``centre[2]``.
        id: the perception target's id, if any.
    """

    centre: np.ndarray
    yaw: float
    label: str
    yaw_period: float = math.pi
    coverage: float = 0.0
    top_height: Optional[float] = None
    id: Optional[int] = None

    def __post_init__(self) -> None:
        c = np.asarray(self.centre, np.float64).reshape(-1)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueRangeError(f"pick target {self.label!r}: centre must be 3 finite coordinates, got {self.centre!r}")
        object.__setattr__(self, "centre", c)
        if not math.isfinite(self.yaw):
            raise ValueRangeError(f"pick target {self.label!r}: yaw must be finite, got {self.yaw}")
        if not (self.yaw_period > 0 and math.isfinite(self.yaw_period)):
            raise ValueRangeError(f"pick target {self.label!r}: yaw_period must be > 0, got {self.yaw_period}")
        if not 0.0 <= self.coverage <= 1.0:
            raise ValueRangeError(f"pick target {self.label!r}: coverage must lie in [0, 1], got {self.coverage}")

    @property
    def height(self) -> float:
        return float(self.centre[2] if self.top_height is None else self.top_height)

    @property
    def name(self) -> str:
        return f"#{self.id} {self.label}" if self.id is not None else self.label


def from_target(target) -> PickTarget:
    """A :class:`PickTarget` from a located perception ``Target``
    (:mod:`rapnet.perception.types`): base-frame centre and yaw, label, coverage
    ``1 - visible_fraction``, yaw period pi/2 for a square size ('2x2') else pi.

    Raises:
        ValueRangeError: the target is not located in the base frame (says why).
    """
    if not target.ok or target.centre_base_m is None:
        why = target.reason or ("no T_base_cam" if target.ok else target.status.value)
        raise ValueRangeError(f"target {target.id} ({target.label}) has no base-frame position: {why}")
    return PickTarget(centre=np.asarray(target.centre_base_m, np.float64), yaw=float(target.yaw_base_rad or 0.0),
                      label=target.label, yaw_period=_yaw_period(target.detection.size),
                      coverage=float(min(1.0, max(0.0, 1.0 - target.visible_fraction))),
                      top_height=target.top_height_m, id=target.id)


def _yaw_period(size) -> float:
    """The yaw symmetry of a brick of ``size`` ('2x4'): pi/2 for a square one, else pi."""
    a, _, b = str(size or "").partition("x")
    return math.pi / 2 if a and a == b else math.pi


@dataclass(frozen=True)
class PlannerConfig:
    """Planner settings (millimetres and seconds, as in ``configs/arm/planner.yaml``)."""

    linear_step_mm: float = 5.0
    suction_dwell_s: float = 0.3
    speed_ratio: float = 1.0
    height_tier_mm: float = 5.0
    press_mm: float = 4.0

    def __post_init__(self) -> None:
        for k in ("linear_step_mm", "height_tier_mm"):
            if not getattr(self, k) > 0:
                raise ConfigError(f"planner: {k} must be > 0, got {getattr(self, k)}")
        if not 0 <= self.press_mm <= 20:
            raise ConfigError(f"planner: press_mm must lie in [0, 20], got {self.press_mm}")
        if not self.suction_dwell_s >= 0:
            raise ConfigError(f"planner: suction_dwell_s must be >= 0, got {self.suction_dwell_s}")
        if not 0 < self.speed_ratio <= 1:
            raise ConfigError(f"planner: speed_ratio must lie in (0, 1], got {self.speed_ratio}")


def load_planner_config(path: str | os.PathLike | None = None) -> PlannerConfig:
    p = Path(path) if path is not None else _CONFIGS / "planner.yaml"
    if not p.is_file():
        raise ConfigError(f"planner config {p} not found")
    return build_dataclass(PlannerConfig, read_yaml_mapping(p, ConfigError, "a planner config mapping"), str(p))


@dataclass
class Waypoint:
    """One motion of a plan: reach ``position``/``yaw`` (joints ``q``), then ``action``."""

    name: str
    position: np.ndarray         # (3,) base frame, metres
    yaw: float
    q: np.ndarray                # (4,) radians
    linear: bool
    action: Optional[str] = None  # 'suction_on', 'suction_off' or None
    time_s: float = 0.0          # estimated time of the motion (and dwell) into this waypoint


@dataclass
class PickPlan:
    target: PickTarget
    bin: Bin
    waypoints: list[Waypoint]

    @property
    def time_s(self) -> float:
        return float(sum(w.time_s for w in self.waypoints))


@dataclass
class Plan:
    """Planned picks (in order), refused targets with the reason, and the start pose."""

    picks: list[PickPlan]
    refused: list[tuple[PickTarget, str]]
    start_q: np.ndarray

    @property
    def time_s(self) -> float:
        return float(sum(p.time_s for p in self.picks))


def _segment(cell: Cell, q_from, p_from, p_to, yaw, period, step, ratio, what, tool=None) -> tuple[np.ndarray, float]:
    """IK of every point of a straight segment; the end joints and the time along it."""
    n = max(1, int(math.ceil(np.linalg.norm(p_to - p_from) / step)))
    q_prev, t = q_from, 0.0
    for s in np.linspace(0.0, 1.0, n + 1)[1:]:
        q = _solve(cell, p_from + s * (p_to - p_from), yaw, period, f"{what} (at {s:.0%} of the way)", tool)
        t += joint_time(cell.arm, q_prev, q) / ratio
        q_prev = q
    return q_prev, t


def _solve(cell: Cell, p, yaw, period, what, tool=None) -> np.ndarray:
    try:
        return ik(cell.arm, p, yaw, tool=tool, yaw_period=period)
    except UnreachableError as exc:
        raise UnreachableError(f"{what} at ({p[0] * 1000:.1f}, {p[1] * 1000:.1f}, {p[2] * 1000:.1f}) mm: {exc}") from None


#: Room (m) kept between a released brick's footprint and its bin's inner walls.
DROP_CLEARANCE_M = 0.004


def _footprint(label: str) -> Optional[tuple[float, float]]:
    """(long, short) metres of the upright brick of class ``label`` ('colour/2x4'), or None."""
    size = label.rpartition("/")[2]
    a, sep, b = size.partition("x")
    if not (sep and a.isdigit() and b.isdigit() and int(a) > 0 and int(b) > 0):
        return None
    long_, short = studs(size)
    return long_ * PITCH_M, short * PITCH_M   # A by B pitches


def drop_points(b: Bin, label: str, clearance: float = DROP_CLEARANCE_M) -> tuple[list[np.ndarray], float]:
    """Release points (3,) on bin ``b``'s floor for a brick of class ``label``, in the order they
    are used, and the yaw (radians, base frame) that lays its long side along the bin's longer side.

    Along each side of the bin the brick's centre may move as far as its footprint (long side
    along the bin's longer side) leaves ``clearance`` to the walls; up to three positions per
    side, at least half the brick's extent along that side apart. Successive points are the
    farthest from those used before (a pile grows evenly). A brick of no known size, or one that
    only fits the bin's middle, has the centre only.
    """
    along_x = b.inner[0] >= b.inner[1]
    yaw = 0.0 if along_x else math.pi / 2
    fp = _footprint(label)
    if fp is None:
        return [b.centre.copy()], yaw
    ext = np.array(fp if along_x else fp[::-1])   # the brick's extent along base x, y
    room = b.inner / 2 - clearance - ext / 2
    axes = []
    for r, e in zip(room, ext):
        n = 1 if r <= 0 else min(3, int(2 * r / (e / 2)) + 1)
        axes.append(np.linspace(-r, r, n) if n > 1 else np.zeros(1))
    grid = [np.array([x, y]) for x in axes[0] for y in axes[1]]
    order = [min(range(len(grid)), key=lambda i: (grid[i][0], grid[i][1]))]
    while len(order) < len(grid):
        left = [i for i in range(len(grid)) if i not in order]
        order.append(max(left, key=lambda i: (min(np.linalg.norm(grid[i] - grid[j]) for j in order), -i)))
    return [b.centre + [grid[i][0], grid[i][1], 0.0] for i in order], yaw


def _plan_one(cell: Cell, t: PickTarget, q0: np.ndarray, cfg: PlannerConfig, tool=None, slot: int = 0) -> PickPlan:
    """The pick of ``t``, released over drop point ``slot`` of its bin (its centre, with the
    brick's own yaw, where the arm cannot reach that point)."""
    b = cell.bin_for(t.label)
    points, yaw = drop_points(b, t.label)
    point = points[slot % len(points)]
    try:
        return _plan_waypoints(cell, t, b, q0, cfg, tool, point, yaw)
    except UnreachableError:
        if np.allclose(point, b.centre):
            raise
        return _plan_waypoints(cell, t, b, q0, cfg, tool, b.centre, t.yaw)


def _plan_waypoints(cell: Cell, t: PickTarget, b: Bin, q0: np.ndarray, cfg: PlannerConfig, tool,
                    drop: np.ndarray, drop_yaw: float) -> PickPlan:
    c, step, ratio = t.centre, cfg.linear_step_mm / 1000.0, cfg.speed_ratio
    safe = max(cell.safe_height, c[2] + cell.approach)
    place = drop + [0.0, 0.0, cell.place_height]
    press = cfg.press_mm / 1000.0
    if c[2] - press < cell.tray_centre[2]:
        raise UnreachableError(f"pick {t.name}: the grasp at z = {1000 * (c[2] - press):.1f} mm would go below "
                               f"the tray's base (z = {1000 * cell.tray_centre[2]:.1f} mm): a target under the tray "
                               f"is a perception error, not a brick")
    # the held brick turns with the tool: from the transfer on, the tool's yaw lays it along the bin
    steps = [("over", [c[0], c[1], safe], False, None, t.yaw),
             ("approach", c + [0, 0, cell.approach], True, "suction_on", t.yaw),
             ("grasp", c - [0, 0, press], True, None, t.yaw), ("lift", c + [0, 0, cell.approach], True, None, t.yaw),
             ("up", [c[0], c[1], safe], True, None, t.yaw),
             ("transfer", [place[0], place[1], safe], False, None, drop_yaw),
             ("place", place, True, "suction_off", drop_yaw), ("retreat", [place[0], place[1], safe], True, None, drop_yaw)]
    wps: list[Waypoint] = []
    q_prev, p_prev = q0, None
    for name, pos, linear, action, yaw in steps:
        pos = np.asarray(pos, np.float64)
        what = f"pick {t.name}: waypoint {name!r}"
        if linear and p_prev is not None:
            q, dt = _segment(cell, q_prev, p_prev, pos, yaw, t.yaw_period, step, ratio, what, tool)
        else:
            q = _solve(cell, pos, yaw, t.yaw_period, what, tool)
            dt = joint_time(cell.arm, q_prev, q) / ratio
        if action:
            dt += cfg.suction_dwell_s
        wps.append(Waypoint(name, pos, yaw, q, linear, action, dt))
        q_prev, p_prev = q, pos
    return PickPlan(t, b, wps)


def plan_picks(cell: Cell, targets: Sequence[PickTarget], start_q=None, config: Optional[PlannerConfig] = None,
               strict: bool = False, tool: Optional[str] = None, filled: Optional[Mapping[str, int]] = None) -> Plan:
    """Order the targets and plan every pick, checking every waypoint before any motion.

    Args:
        cell: the work cell (arm, bins, heights).
        targets: bricks to pick.
        start_q: (4,) joints the arm starts from (default: the arm's home pose).
        config: planner settings (default: ``configs/arm/planner.yaml``).
        strict: raise on the first refused pick instead of listing it in ``Plan.refused``.
        tool: the tool whose point the targets are for (default the arm's default tool):
            the driver that runs the plan must use the same one.
        filled: bin name -> bricks already released into it (:func:`drop_points`: the next
            drop point of each bin follows on from them).

    Raises:
        UnreachableError / ConfigError (only with ``strict``): naming the pick, the
            waypoint and the limit it breaks (or that no bin takes its class).
    """
    cfg = config or load_planner_config()
    q = np.asarray(cell.arm.home if start_q is None else start_q, np.float64)
    tier = cfg.height_tier_mm / 1000.0
    order = sorted(targets, key=lambda t: (-math.floor(t.height / tier + 1e-9), t.coverage))
    picks, refused = [], []
    count = dict(filled or {})
    for t in order:
        try:
            name = cell.bin_for(t.label).name
            pp = _plan_one(cell, t, q, cfg, tool, slot=count.get(name, 0))
        except (UnreachableError, ConfigError) as exc:
            if strict:
                raise
            refused.append((t, str(exc)))
            continue
        picks.append(pp)
        count[name] = count.get(name, 0) + 1
        q = pp.waypoints[-1].q
    return Plan(picks, refused, np.asarray(cell.arm.home if start_q is None else start_q, np.float64))


@dataclass
class ExecutionReport:
    """What :func:`execute` did: the waypoints reached, the picks finished, any error."""

    done: list[tuple[str, str, np.ndarray]] = field(default_factory=list)   # (pick, waypoint, q sent)
    picked: list[str] = field(default_factory=list)
    error: Optional[str] = None

    @property
    def ok(self) -> bool:
        return self.error is None


def execute(plan: Plan, driver, wait: bool = True) -> ExecutionReport:
    """Run a plan on any connected :class:`rapnet.arm.driver.ArmDriver`.

    Joint waypoints go as ``move_joints(q)``; straight ones as ``move_to(..., linear=True)``
    (which checks the path again). On any error the arm is stopped at once
    (``emergency_stop``) and the report says where and why; errors that are not
    RapnetErrors (bugs, Ctrl-C) propagate after the stop.
    """
    rep = ExecutionReport()
    try:
        for pick in plan.picks:
            t = pick.target
            for w in pick.waypoints:
                if w.linear:
                    q = driver.move_to(w.position, w.yaw, linear=True, wait=wait, yaw_period=t.yaw_period)
                else:
                    q = driver.move_joints(w.q, wait=wait)
                if w.action == "suction_on":
                    driver.set_suction(True)
                elif w.action == "suction_off":
                    driver.set_suction(False)
                rep.done.append((t.name, w.name, np.asarray(q)))
            rep.picked.append(t.name)
    except BaseException as exc:
        try:
            driver.emergency_stop()
        finally:
            where = f"{rep.done[-1][0]} after {rep.done[-1][1]!r}" if rep.done else "before the first waypoint"
            rep.error = f"stopped {where}: {type(exc).__name__}: {exc}"
        if not isinstance(exc, RapnetError):
            raise
    return rep


def format_plan(plan: Plan) -> str:
    """A table of the planned picks (waypoints, positions in mm, joints in degrees, times)
    and the refused targets with their reasons."""
    lines = [f"{'pick':<22} {'waypoint':<9} {'motion':<6} {'x':>7} {'y':>7} {'z':>6}   "
             f"{'base':>7} {'rear':>6} {'fore':>6} {'wrist':>7} {'t (s)':>6}  action"]
    for k, pk in enumerate(plan.picks, 1):
        for w in pk.waypoints:
            x, y, z = w.position * 1000
            j = np.degrees(w.q)
            lines.append(f"{(str(k) + '. ' + pk.target.name)[:22]:<22} {w.name:<9} {'line' if w.linear else 'joint':<6} "
                         f"{x:7.1f} {y:7.1f} {z:6.1f}   {j[0]:7.1f} {j[1]:6.1f} {j[2]:6.1f} {j[3]:7.1f} "
                         f"{w.time_s:6.2f}  {w.action or ''}")
        lines.append(f"{'':<22} -> bin {pk.bin.name}, {pk.time_s:.2f} s")
    lines.append(f"{len(plan.picks)} pick(s) planned, cycle time ~{plan.time_s:.1f} s "
                 f"({plan.time_s / max(1, len(plan.picks)):.1f} s per pick; joint top speeds, no acceleration)")
    for t, why in plan.refused:
        lines.append(f"refused {t.name}: {why}")
    return "\n".join(lines)


def targets_from_records(records) -> tuple[list[PickTarget], list[tuple[str, str]]]:
    """Pick targets from ``rapnet locate --json`` records (a list, or ``{"targets": [...]}``):
    ``centre_base_m``, ``yaw_base_deg``, ``class``, ``size``, ``visible_fraction``,
    ``top_height``, ``status``, ``id``. Records that are not ``ok`` or lack a base-frame
    position come back as (name, reason) pairs.

    Raises:
        FormatError: not a list of mappings.
    """
    from rapnet.errors import FormatError

    if isinstance(records, dict):
        records = records.get("targets")
    if not isinstance(records, list) or not all(isinstance(r, dict) for r in records):
        raise FormatError("expected a list of target records (as `rapnet locate --json` writes)")
    out, skipped = [], []
    for k, r in enumerate(records):
        name = f"#{r.get('id', k)} {r.get('class', '?')}"
        if r.get("status", "ok") != "ok":
            skipped.append((name, f"{r.get('status')}: {r.get('reason', '')}".rstrip(": ")))
            continue
        if r.get("centre_base_m") is None:
            skipped.append((name, "no base-frame position (was T_base_cam given to rapnet locate?)"))
            continue
        try:
            out.append(PickTarget(centre=np.asarray(r["centre_base_m"], np.float64),
                                  yaw=math.radians(float(r.get("yaw_base_deg") or 0.0)), label=str(r.get("class", "?")),
                                  yaw_period=_yaw_period(r.get("size")),
                                  coverage=min(1.0, max(0.0, 1.0 - float(r.get("visible_fraction", 1.0)))),
                                  top_height=None if r.get("top_height") is None else float(r["top_height"]),
                                  id=r.get("id", k)))
        except (TypeError, ValueError) as exc:
            raise FormatError(f"target record {k}: {exc}") from None
    return out, skipped
