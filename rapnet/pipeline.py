"""The pick loop: frames -> detect -> ROI stereo -> localise -> plan -> drive, until the tray
is empty.

One *look* is: move the arm to the cell's view pose (out of the cameras' way), take a
rectified stereo pair, locate every brick (:class:`rapnet.perception.pipeline.BrickLocator`:
colour/shape detection on a full-frame disparity, then ROI stereo per brick over the
disparities of the reachable depths), and plan every located brick
(:func:`rapnet.arm.planner.plan_picks`: every waypoint checked against the limits before
any motion). The first planned pick (highest, least covered) is carried out in two halves:
down, grasp and lift; then, if the vacuum sensor (where the driver has one) says the cup
holds something, transfer to the bin of the brick's class and release it over the bin's next
drop point (the loop counts the bricks it has released into each bin, so that they spread
over its floor: :func:`rapnet.arm.planner.drop_points`). Then the loop
looks again, since picking one brick from a pile moves the others.

The loop sees the cell only through its cameras, on the simulated cell exactly as on a
real one. An optional *scorer* (:class:`SimScorer`) compares what happened with the
simulator's true poses after each pick and at the end; nothing the loop decides reads it.
"""

from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Optional, Protocol

import numpy as np

from rapnet.arm.cell import Cell
from rapnet.arm.driver import ArmDriver
from rapnet.arm.kinematics import JOINTS, fk, ik
from rapnet.arm.planner import PickPlan, Plan, execute, from_target, load_planner_config, plan_picks
from rapnet.errors import ConfigError, RapnetError
from rapnet.perception.report import draw_targets
from rapnet.perception.workspace import Workspace
from rapnet.roi import Box
from rapnet.types import StereoPair

__all__ = ["Camera", "PickLoopConfig", "PickRecord", "EpisodeResult", "PickLoop", "SimScorer", "T_base_cam_for",
           "HandoverResult", "run_handover"]

GRASP_WAYPOINTS = ("over", "approach", "grasp", "lift")
#: The annotated frames show the tray enlarged to about this many columns, at most this many times.
VIEW_WIDTH_PX, VIEW_MAX_SCALE = 640, 3.0


class Camera(Protocol):
    """A source of rectified stereo pairs (the simulated cell, or a rectified camera stream)."""

    def capture(self) -> StereoPair: ...


@dataclass(frozen=True)
class PickLoopConfig:
    """Args:
        max_picks: stop after this many pick attempts.
        max_failures: stop after this many failed attempts in a row (a brick that cannot
            be grasped, an alarm).
        annotate: keep an annotated frame of every look (for the strip / video).
        avoid_radius: after a failed pick, targets within this distance (metres) of it are
            passed over until a pick succeeds.
        empty_looks: frames (each with fresh sensor noise) that must all find no brick before
            the loop stops: a frame's detection can miss a brick the next one finds.
    """

    max_picks: int = 40
    max_failures: int = 3
    annotate: bool = True
    avoid_radius: float = 0.015
    empty_looks: int = 2

    def __post_init__(self) -> None:
        if self.empty_looks < 1:
            raise ConfigError(f"empty_looks must be >= 1, got {self.empty_looks}")
        if self.max_picks < 1 or self.max_failures < 1:
            raise ConfigError(f"max_picks and max_failures must be >= 1, got {self.max_picks}, {self.max_failures}")
        if not self.avoid_radius >= 0:
            raise ConfigError(f"avoid_radius must be >= 0 m, got {self.avoid_radius}")


@dataclass
class PickRecord:
    """One pick attempt. Positions in the base frame (metres), joints in radians.

    ``result``: 'placed' (released over its bin), 'missed' (the cup came up empty),
    'alarm' (the arm stopped on an alarm). A scorer adds ``true_label``, ``outcome``
    ('sorted', 'wrong_bin', 'dropped', ...) and ``position_error_m``.
    """

    n: int
    label: str
    position: np.ndarray
    yaw: float
    grasp_q: np.ndarray
    bin: str
    result: str
    reason: str = ""
    cycle_s: float = 0.0
    planned_s: float = 0.0
    perception_s: float = 0.0
    true_label: Optional[str] = None
    outcome: Optional[str] = None
    position_error_m: Optional[float] = None


@dataclass
class EpisodeResult:
    picks: list[PickRecord] = field(default_factory=list)
    looks: int = 0
    stop_reason: str = ""
    refused: list[tuple[str, str]] = field(default_factory=list)   # (target, why) of the last look
    frames: list[np.ndarray] = field(default_factory=list)
    timings: dict = field(default_factory=lambda: collections.defaultdict(float))
    score: dict = field(default_factory=dict)                      # filled by a scorer


def T_base_cam_for(cell: Cell, q_view: np.ndarray, tool: Optional[str] = None) -> np.ndarray:
    """The camera pose in the base frame for the cell's mount: the fixed ``T_base_cam``, or
    ``T_base_tool(q) . T_tool_cam`` for cameras on the arm."""
    if cell.camera_mount == "fixed":
        if cell.T_base_cam is None:
            raise ConfigError(f"{cell.path}: camera_mount 'fixed' needs T_base_cam (run `rapnet arm handeye`)")
        return cell.T_base_cam
    if cell.T_tool_cam is None:
        raise ConfigError(f"{cell.path}: camera_mount 'on_arm' needs T_tool_cam")
    from rapnet.arm.handeye import T_base_cam_on_arm

    return T_base_cam_on_arm(cell.arm, q_view, cell.T_tool_cam, tool=tool)


def _half(pick: PickPlan, grasp: bool, start_q) -> Plan:
    """The grasp half of a pick (down, grasp, lift) or the rest (transfer, place, retreat)."""
    wps = [w for w in pick.waypoints if (w.name in GRASP_WAYPOINTS) == grasp]
    return Plan([PickPlan(pick.target, pick.bin, wps)], [], start_q)


class PickLoop:
    """Runs pick episodes on one cell with one camera, locator and driver.

    Args:
        cell: the work cell (arm, bins, heights, camera mount).
        camera: rectified stereo pairs (:class:`Camera`).
        locator: a :class:`~rapnet.perception.pipeline.BrickLocator` for the camera's rig
            (its ``T_base_cam`` is set from the cell before each look).
        driver: a connected :class:`~rapnet.arm.driver.ArmDriver`.
        config: loop settings.
        recorder: an optional :class:`~rapnet.io.recording.Recorder`.
        scorer: optional; called after each pick and at the end (simulation only).
        log: a callable for progress lines (e.g. print), or None.
        known_tray: hand the locator the cell's tray (floor plane and region,
            :class:`~rapnet.perception.workspace.Workspace`) unless it has one already.
    """

    def __init__(self, cell: Cell, camera: Camera, locator, driver: ArmDriver,
                 config: PickLoopConfig = PickLoopConfig(), recorder=None, scorer=None,
                 log: Optional[Callable[[str], None]] = None, known_tray: bool = True) -> None:
        self.known_tray = known_tray
        self.cell, self.camera, self.locator, self.driver = cell, camera, locator, driver
        self.config, self.recorder, self.scorer, self.log = config, recorder, scorer, log or (lambda s: None)
        self._step = 0
        self._failed: list[np.ndarray] = []
        self._passed_over = 0
        self._filled: collections.Counter = collections.Counter()   # bin name -> bricks released into it
        self._view_box: Optional[Box] = None   # the part of the frame the annotated frames show (_view)
        self._view_scale = 1.0
        self.planner_config = load_planner_config()

    # -- one look -------------------------------------------------------------------
    def look(self, result: EpisodeResult):
        """View pose, a frame, the located bricks and the plan of every located one."""
        t0 = time.perf_counter()
        q_view = self.driver.move_joints(self.cell.view_pose)
        self._wait()
        T = T_base_cam_for(self.cell, q_view, tool=self.driver.tool)
        self.locator.T_base_cam = T
        if self.known_tray and getattr(self.locator, "workspace", False) is None:
            self.locator.workspace = Workspace.from_cell(self.cell)
        t1 = time.perf_counter()
        pair = self.camera.capture()
        t2 = time.perf_counter()
        located = self.locator.locate(pair.left, pair.right)
        t3 = time.perf_counter()
        placed = [t for t in located.targets if t.ok and t.centre_base_m is not None]
        targets = [t for t in placed if not self._near_a_failure(t.centre_base_m)]
        self._passed_over = len(placed) - len(targets)
        plan = self._plan(targets, q_view)
        t4 = time.perf_counter()
        result.looks += 1
        for k, v in (("move_to_view", t1 - t0), ("capture", t2 - t1), ("perception", t3 - t2), ("plan", t4 - t3)):
            result.timings[k] += v
        if self.config.annotate:
            view, scale = self._view(located.floor, pair.left.shape)
            result.frames.append(draw_targets(pair.left, located.targets, view=view, scale=scale))
        self._record_look(pair, located, T)
        return plan, located, t3 - t2

    def _view(self, floor, shape) -> tuple[Optional[Box], float]:
        """The part of the frame the annotated frames show, and its enlargement: the tray (the
        first look's tray region, with a tenth of its size around it) enlarged to about
        ``VIEW_WIDTH_PX`` columns, the same for every frame of the run; the whole frame until a
        look has found the tray."""
        if self._view_box is None and floor is not None and floor.region is not None and floor.region.any() \
                and (floor.tray_found or floor.known):
            H, W = shape[:2]
            ys, xs = np.nonzero(floor.region)
            mx, my = max(8, (xs.max() - xs.min()) // 10), max(8, (ys.max() - ys.min()) // 10)
            x0, y0 = max(0, int(xs.min()) - mx), max(0, int(ys.min()) - my)
            x1, y1 = min(W, int(xs.max()) + 1 + mx), min(H, int(ys.max()) + 1 + my)
            self._view_box = Box(x0, y0, x1 - x0, y1 - y0)
            self._view_scale = float(min(VIEW_MAX_SCALE, max(1.0, VIEW_WIDTH_PX / (x1 - x0))))
        return self._view_box, self._view_scale

    def _plan(self, targets: list, q_view: np.ndarray) -> Plan:
        """The plan of the sure targets; of every target only when no sure one can be picked.

        A doubtful target (``Target.doubt``: e.g. its ROI match and the detection disparity
        disagree on its height) is often a piece of a brick (a shaded face, a fragment) whose
        size, and so its bin, is a guess; a sure pick first often clears the view of it.
        """
        def plan(ts):
            return plan_picks(self.cell, [from_target(t) for t in ts], start_q=q_view, config=self.planner_config,
                              tool=self.driver.tool, filled=self._filled)

        sure = [t for t in targets if not t.doubt]
        if sure:
            first = plan(sure)
            if first.picks or len(sure) == len(targets):
                return first
        return plan(targets)

    def _record_look(self, pair, located, T) -> None:
        if self.recorder is None:
            return
        calib = pair.calibration
        self.recorder.set_step(self._step, getattr(self.driver, "sim_time", None))
        self.recorder.log_camera(pair.left, T, calib.focal_px, calib.principal_point,
                                 located.detection_disparity, calib.baseline_m)
        ok = [t for t in located.targets if t.ok and t.centre_base_m is not None]
        if ok:
            self.recorder.log_targets(np.array([t.centre_base_m for t in ok]), [t.label for t in ok])
        self._record_arm()

    def _record_arm(self) -> None:
        if self.recorder is None:
            return
        q = self.driver.joints()
        p, _ = fk(self.cell.arm, q, tool=self.driver.tool)
        holding = getattr(self.driver, "holding", None)
        self.recorder.log_arm(q, p, JOINTS, holding=bool(holding and holding() is not None))
        self._step += 1

    def _wait(self) -> None:
        _wait(self.driver)

    def _near_a_failure(self, p: np.ndarray) -> bool:
        """A target where a pick has just failed is passed over until another pick succeeds
        (the cup came up empty there: try another brick first, it may free this one)."""
        return any(float(np.linalg.norm(np.asarray(p) - f)) < self.config.avoid_radius for f in self._failed)

    # -- one pick -------------------------------------------------------------------
    def pick(self, pick: PickPlan, n: int, start_q: np.ndarray, perception_s: float) -> PickRecord:
        t = pick.target
        grasp_q = next(w.q for w in pick.waypoints if w.name == "grasp")
        rec = PickRecord(n, t.label, t.centre, t.yaw, grasp_q, pick.bin.name, "placed",
                         planned_s=pick.time_s, perception_s=perception_s)
        if self.scorer is not None:
            self.scorer.before_pick()
        t_sim0 = getattr(self.driver, "sim_time", None)
        w0 = time.perf_counter()
        first = execute(_half(pick, True, start_q), self.driver)
        self._record_arm()
        holding = getattr(self.driver, "holding", None)
        if self.scorer is not None:
            self.scorer.after_grasp(rec, self.driver)
        if not first.ok:
            rec.result, rec.reason = "alarm", first.error
            self._recover()
        elif holding is not None and holding() is None:
            rec.result, rec.reason = "missed", "the vacuum sensor reads nothing held after the lift"
            self.driver.set_suction(False)
            self._rise()
        else:
            second = execute(_half(pick, False, grasp_q), self.driver)
            self._wait()
            self._record_arm()
            if not second.ok:
                rec.result, rec.reason = "alarm", second.error
                self._recover()
        t_sim1 = getattr(self.driver, "sim_time", None)
        rec.cycle_s = (t_sim1 - t_sim0) if t_sim0 is not None else time.perf_counter() - w0
        return rec

    def _recover(self) -> None:
        """After an alarm: alarms cleared first (an alarmed arm refuses queued commands,
        suction included), suction off, straight up to the transfer height, then the view pose."""
        try:
            self.driver.clear_alarms()
            self.driver.set_suction(False)
            self._rise()
        except RapnetError as exc:
            self.log(f"could not recover after the alarm: {exc}")
            raise

    def _rise(self) -> None:
        """Straight up to the transfer height where the tool is, before any joint sweep
        (a sweep at grasp height would drag the cup through the pile or a wall)."""
        p, yaw = self.driver.pose()
        if p[2] < self.cell.safe_height - 1e-3:
            try:
                self.driver.move_to([p[0], p[1], self.cell.safe_height], yaw, linear=True)
            except RapnetError as exc:   # e.g. no straight path up: the view pose move still follows
                self.log(f"could not rise straight up: {exc}")
        self._wait()

    # -- an episode -----------------------------------------------------------------
    def run(self) -> EpisodeResult:
        """Pick until no located brick is left (or the limits of the config); returns what happened."""
        result = EpisodeResult()
        failures = 0
        if self.scorer is not None:
            self.scorer.start()
        while len(result.picks) < self.config.max_picks:
            plan, located, perception_s = self.look(result)
            for _ in range(self.config.empty_looks - 1):
                if any(t.ok for t in located.targets):
                    break
                plan, located, perception_s = self.look(result)
            result.refused = [(t.name, why) for t, why in plan.refused]
            if not plan.picks:
                n_ok = sum(t.ok for t in located.targets)
                if n_ok == 0:
                    result.stop_reason = "no brick left to pick"
                elif self._passed_over == n_ok:
                    result.stop_reason = f"{n_ok} located brick(s) left, each where a pick has failed"
                else:
                    result.stop_reason = (f"{n_ok} located brick(s), none reachable: " +
                                          "; ".join(w for _, w in result.refused[:3]))
                break
            rec = self.pick(plan.picks[0], len(result.picks) + 1, self.driver.joints(), perception_s)
            result.picks.append(rec)
            self.log(_pick_line(rec))
            if rec.result == "placed":
                failures, self._failed = 0, []
                self._filled[rec.bin] += 1
            else:
                failures += 1
                self._failed.append(np.asarray(rec.position))
            if failures >= self.config.max_failures:
                result.stop_reason = f"{failures} failed picks in a row"
                break
        else:
            result.stop_reason = f"max_picks ({self.config.max_picks}) reached"
        if self.scorer is not None:
            result.score = self.scorer.finish(result)
        return result


def _pick_line(r: PickRecord) -> str:
    x, y, z = (1000 * r.position).round(1)
    j = np.degrees(r.grasp_q).round(1)
    s = (f"{r.n:>3} {r.label:<24} ({x:6.1f}, {y:6.1f}, {z:5.1f}) mm  q=({j[0]:6.1f}, {j[1]:5.1f}, {j[2]:5.1f}, "
         f"{j[3]:6.1f}) deg  -> {r.bin:<7} {r.result}")
    if r.outcome:
        s += f" / {r.outcome}"
    if r.position_error_m is not None:
        s += f"  err {1000 * r.position_error_m:.1f} mm"
    return s + (f"  ({r.reason})" if r.reason and r.result != "placed" else "")


class SimScorer:
    """Scores an episode against the simulator's true poses (never seen by the loop).

    After each grasp it notes which true brick the cup holds (the position error is the
    distance from the perceived top-face centre to that brick's true one); at the end each
    brick that started in the tray ends as 'sorted' (in the bin its true class belongs to),
    'wrong_bin', 'in_tray' or 'elsewhere'.
    """

    def __init__(self, sim, cell: Cell) -> None:
        self.sim, self.cell = sim, cell
        self.start_ids: list[int] = []

    def start(self) -> None:
        self.start_ids = [o.id for o in self.sim.truth() if o.label is not None and o.region == "tray"]

    def before_pick(self) -> None:
        """The true poses just before a pick (the held brick is scored where it lay)."""
        self._before = {o.id: o for o in self.sim.truth()}

    def after_grasp(self, rec: PickRecord, driver) -> None:
        held = driver.holding() if hasattr(driver, "holding") else None
        truth = getattr(self, "_before", None) or {o.id: o for o in self.sim.truth()}
        if held is not None and held in truth:
            o = truth[held]
            rec.true_label = o.label
            rec.position_error_m = float(np.linalg.norm(np.asarray(o.top) - rec.position))
        else:  # the nearest true brick top, for the error of a missed grasp
            tops = [(float(np.linalg.norm(np.asarray(o.top) - rec.position)), o) for o in truth.values() if o.label]
            if tops:
                d, o = min(tops, key=lambda x: x[0])
                rec.true_label, rec.position_error_m = o.label, d

    def finish(self, result: EpisodeResult) -> dict:
        truth = {o.id: o for o in self.sim.truth()}
        outcomes = collections.Counter()
        for i in self.start_ids:
            o = truth[i]
            right = self.cell.bin_for(o.label).name
            if o.region == right:
                outcomes["sorted"] += 1
            elif o.region in {b.name for b in self.cell.bins}:
                outcomes["wrong_bin"] += 1
            elif o.region == "tray":
                outcomes["in_tray"] += 1
            else:
                outcomes["elsewhere"] += 1
        for rec in result.picks:
            if rec.true_label is not None:
                rec.outcome = ("missed" if rec.result == "missed" else rec.result if rec.result != "placed" else
                               "sorted" if self.cell.bin_for(rec.true_label).name == rec.bin else "wrong_bin")
        n = len(self.start_ids)
        errs = [r.position_error_m for r in result.picks if r.position_error_m is not None and r.result != "missed"]
        return {"bricks": n, "sorted": outcomes["sorted"], "sorted_fraction": outcomes["sorted"] / n if n else 1.0,
                "outcomes": dict(outcomes),
                "pick_results": dict(collections.Counter(r.result for r in result.picks)),
                "median_position_error_mm": float(np.median(errs) * 1000) if errs else None,
                "cycle_time_per_brick_s": (float(np.mean([r.cycle_s for r in result.picks if r.result == "placed"]))
                                           if any(r.result == "placed" for r in result.picks) else None)}


# -- handover ---------------------------------------------------------------------------
@dataclass
class HandoverResult:
    """What a handover run did: per frame the fix and the decision, and how it ended.

    ``closed_at_frame``: the frame the gripper closed at (None if it never did);
    ``holding``: the driver's grasp readback after closing (the sim's gripper sensor);
    ``fix_errors_m``: per frame, the distance of the perceived grasp point from the true
    object centre (a scorer fills it; simulation only).
    """

    frames: int = 0
    closed_at_frame: Optional[int] = None
    holding: Optional[bool] = None
    decisions: list[str] = field(default_factory=list)
    fix_errors_m: list[float] = field(default_factory=list)
    stage_s: dict = field(default_factory=lambda: collections.defaultdict(float))
    images: list[np.ndarray] = field(default_factory=list)
    stop_reason: str = ""


def run_handover(camera: Camera, driver: ArmDriver, cell: Cell, method: str = "luo-onnx-roi",
                 config=None, max_frames: int = 200, frame_period_s: float = 0.1, z_near=(0.12, 0.32),
                 depth_offset_m: float = 0.005, self_filter_m: float = 0.045,
                 truth: Optional[Callable[[], np.ndarray]] = None,
                 annotate_every: int = 5, log: Optional[Callable[[str], None]] = None) -> HandoverResult:
    """Follow an object held in front of the cameras and take it with the gripper.

    Each frame, with the arm waiting at the view pose: capture; track the object
    (:class:`rapnet.perception.track.MultiTracker` over a
    :class:`~rapnet.perception.near.NearObjectDetector`: detect once by depth, then CSRT,
    re-detecting on loss); ROI stereo in its box over the near depths only; its grasp
    point (the median surface point, ``depth_offset_m`` further along the viewing ray, in
    the base frame); a :class:`~rapnet.arm.handover.HandoverController` decision. Once the
    object has been held steady, the tool moves to it and the gripper closes. Points
    within ``self_filter_m`` of the arm's links up to the wrist are left out throughout,
    so the arm is never taken for the object. ``truth`` (simulation only) returns the true
    object centre for scoring the fixes.
    """
    import cv2

    from rapnet.arm.handover import Action, HandoverConfig, HandoverController
    from rapnet.arm.kinematics import distance_to_links, link_points
    from rapnet.perception.near import NearObjectDetector, locate_near
    from rapnet.perception.track import MultiTracker, TrackConfig
    from rapnet.stereo import StereoMatcher

    log = log or (lambda s: None)
    ctl = HandoverController(cell.arm, config or HandoverConfig(), tool=driver.tool)
    matcher = StereoMatcher.from_preset(method)
    res = HandoverResult()
    tracker = None
    driver.set_gripper(False)
    q_view = driver.move_joints(cell.view_pose)
    _wait(driver)
    T = T_base_cam_for(cell, q_view, tool=driver.tool)

    def ignore(points_cam: np.ndarray) -> np.ndarray:
        """The arm's own points (within ``self_filter_m`` of its links up to the wrist)."""
        links = link_points(cell.arm, driver.joints(), tool=driver.tool)[:4]
        return distance_to_links(points_cam @ T[:3, :3].T + T[:3, 3], links) < self_filter_m

    def reachable(centre_cam: np.ndarray) -> bool:
        """Only an object the arm can reach is offered to it."""
        try:
            ik(cell.arm, T[:3, :3] @ centre_cam + T[:3, 3], 0.0, tool=driver.tool, yaw_period=math.pi)
            return True
        except RapnetError:
            return False

    for frame in range(max_frames):
        t0 = time.perf_counter()
        pair = camera.capture()
        if tracker is None:
            det = NearObjectDetector(pair.calibration, z_near=z_near, ignore=ignore, accept=reachable)
            tracker = MultiTracker(det, TrackConfig(tracker="csrt", redetect_every=0, match_colour=False))
        tracker.detector.set_right(pair.right)
        t1 = time.perf_counter()
        live = [t for t in tracker.update(pair.left).targets if t.ok]
        if not live:   # nothing followed (not yet brought in, or lost): look for it afresh next frame
            tracker.request_redetect()
        t2 = time.perf_counter()
        grasp = None
        if live:
            fix = locate_near(matcher, pair.left, pair.right, live[0].detection.box, pair.calibration, z_near,
                              ignore=ignore)
            if fix is not None:
                c = fix.centre_cam_m + depth_offset_m * fix.centre_cam_m / np.linalg.norm(fix.centre_cam_m)
                grasp = T[:3, :3] @ c + T[:3, 3]
                if truth is not None:
                    res.fix_errors_m.append(float(np.linalg.norm(grasp - truth())))
        t3 = time.perf_counter()
        d = ctl.step(grasp)
        res.decisions.append(d.action.value)
        res.frames = frame + 1
        for k, v in (("capture", t1 - t0), ("track", t2 - t1), ("roi_stereo", t3 - t2)):
            res.stage_s[k] += v
        if frame % annotate_every == 0 or d.action != Action.WAIT:
            img = pair.left.copy()
            for t in live:
                b = t.detection.box
                cv2.rectangle(img, (b.x, b.y), (b.x + b.w - 1, b.y + b.h - 1), (60, 220, 60), 2)
            cv2.putText(img, f"{frame}: {d.action.value}: {d.reason[:48]}", (8, 20), cv2.FONT_HERSHEY_PLAIN, 1.1,
                        (255, 255, 255), 1, cv2.LINE_AA)
            res.images.append(img)
        if d.action == Action.GRASP:
            try:
                driver.move_to(d.position, 0.0, wait=True, yaw_period=math.pi / 2)
            except RapnetError as exc:
                res.stop_reason = f"the grasp move failed: {exc}"
                break
            driver.set_gripper(True)
            res.closed_at_frame = frame
            held = getattr(driver, "holding", None)
            res.holding = None if held is None else held() is not None
            res.images.append(camera.capture().left.copy())
            res.stop_reason = f"gripper closed at frame {frame} ({d.reason})"
            break
        if d.action == Action.GIVE_UP:
            res.stop_reason = d.reason
            break
        advance = getattr(driver, "advance", None)
        if advance is not None:
            advance(frame_period_s)
    else:
        res.stop_reason = f"no grasp within {max_frames} frames"
    log(res.stop_reason)
    return res


def _wait(driver) -> None:
    wait = getattr(driver, "wait", None)
    if wait is not None:
        wait()
