"""Hand-eye calibration from 3D point pairs: where the camera stands in the base frame.

The tool (or a marker on it) is driven to N >= 6 well-spread, non-coplanar points. Each
point is known in the base frame (forward kinematics of the joints the arm reports) and
located by stereo in the camera frame; the rigid transform ``T_base_cam`` with
``p_base = R p_cam + t`` is fitted by least squares (Kabsch / Umeyama without scale,
through an SVD), optionally inside RANSAC to drop points the stereo got wrong.

Why not ``cv2.calibrateHandEye`` (AX = XB): it solves from pairs of tool *rotations*,
and needs at least two motions about non-parallel axes. This arm's parallelogram keeps
the flange vertical, so every tool rotation turns about the base's z axis; the rotation
part of AX = XB is then degenerate (the camera's rotation about any axis but z, and its
height, cannot be recovered). Point pairs need no tool rotation at all.

For a camera on the arm, ``T_base_cam(q) = T_base_tool(q) . T_tool_cam``
(:func:`T_base_tool`, :func:`T_base_cam_on_arm`).

With a marker on the tool (``marker_mm`` in the arm config), the cell calibrates itself:
:mod:`rapnet.arm.marker_handeye` drives, locates (:mod:`rapnet.perception.marker`) and fits.
In simulation::

    rapnet arm handeye --sim --points 12 --seed 0 --out T_base_cam.yaml --check --write-cell cell.yaml
    rapnet pick --cell cell.yaml          # the pick loop now uses the fitted mount

``--write-cell`` copies ``configs/arm/cell_sim.yaml`` with ``T_base_cam:`` naming the fit
(absolute paths); ``SimCell(cell="cell.yaml")`` then hands the fit to the pick loop as
``sim.cell.T_base_cam`` and keeps the truth in ``sim.T_base_cam`` (``sim.calibration_error()``).

Metres inside; the pairs CSV speaks millimetres (columns
``x_base,y_base,z_base,x_cam,y_cam,z_cam``).
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Sequence

import numpy as np
import yaml

from rapnet.arm.kinematics import ArmModel, fk
from rapnet.errors import CalibrationError, FormatError, RapnetError, ShapeError, UnreachableError
from rapnet.io.atomic import atomic_write_text

__all__ = ["HandEyeFit", "PairSet", "fit_rigid", "check_spread", "fit_handeye", "write_transform",
           "read_pairs_csv", "write_pairs_csv", "T_base_tool", "T_base_cam_on_arm", "spread_points",
           "collect_pairs", "transform_error", "CSV_COLUMNS"]

CSV_COLUMNS = ("x_base", "y_base", "z_base", "x_cam", "y_cam", "z_cam")


@dataclass
class HandEyeFit:
    """A fitted ``T_base_cam`` (4, 4) with its residuals (metres) and which pairs it used."""

    T_base_cam: np.ndarray
    residuals: np.ndarray            # (N,) |R p_cam + t - p_base| of every pair
    inliers: np.ndarray              # (N,) bool
    rms: float                       # over the inliers
    max: float                       # over the inliers

    def summary(self) -> str:
        n, k = len(self.inliers), int(self.inliers.sum())
        return (f"{k}/{n} pairs used, RMS {self.rms * 1000:.3f} mm, max {self.max * 1000:.3f} mm"
                + (f", {n - k} rejected (worst {self.residuals[~self.inliers].max() * 1000:.1f} mm)" if k < n else ""))


def _points(a, name: str) -> np.ndarray:
    a = np.asarray(a, np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ShapeError(f"{name} must be (N, 3) points, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise CalibrationError(f"{name} holds NaN or infinite coordinates")
    return a


def fit_rigid(base, cam) -> np.ndarray:
    """The rigid ``T_base_cam`` (4, 4) minimising sum |R cam_i + t - base_i|^2 (no scale).

    Args:
        base, cam: (N, 3) float, metres, N >= 3 non-collinear.
    """
    base, cam = _points(base, "base points"), _points(cam, "camera points")
    if base.shape != cam.shape:
        raise ShapeError(f"base and camera points differ in shape: {base.shape} vs {cam.shape}")
    mb, mc = base.mean(0), cam.mean(0)
    H = (cam - mc).T @ (base - mb)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = mb - R @ mc
    return T


def check_spread(points, min_points: int = 6, min_thickness: float = 0.01, min_width: float = 0.02) -> None:
    """Refuse point sets that cannot pin a camera down.

    Args:
        points: (N, 3) metres.
        min_points: fewest pairs accepted.
        min_thickness: smallest RMS distance (m) from the best-fit plane: coplanar sets fail.
        min_width: smallest RMS distance (m) from the best-fit line: collinear sets fail.

    Raises:
        CalibrationError: too few, collinear or coplanar points (the message says what to do).
    """
    p = _points(points, "points")
    if len(p) < min_points:
        raise CalibrationError(f"hand-eye needs at least {min_points} point pairs, got {len(p)}")
    s = np.linalg.svd(p - p.mean(0), compute_uv=False) / math.sqrt(len(p))
    if s[1] < min_width:
        raise CalibrationError(
            f"the points are (nearly) collinear: RMS {s[1] * 1000:.1f} mm off their best line "
            f"(need >= {min_width * 1000:.0f} mm); spread them over the work volume")
    if s[2] < min_thickness:
        raise CalibrationError(
            f"the points are (nearly) coplanar: RMS {s[2] * 1000:.1f} mm off their best plane "
            f"(need >= {min_thickness * 1000:.0f} mm); add points at other heights")


def _residuals(T: np.ndarray, base: np.ndarray, cam: np.ndarray) -> np.ndarray:
    return np.linalg.norm(cam @ T[:3, :3].T + T[:3, 3] - base, axis=1)


def fit_handeye(base, cam, ransac_threshold: Optional[float] = None, iterations: int = 300,
                seed: int = 0, min_points: int = 6, min_thickness: float = 0.01) -> HandEyeFit:
    """Fit ``T_base_cam`` from point pairs, optionally rejecting outliers by RANSAC.

    Args:
        base: (N, 3) points in the base frame, metres (from FK).
        cam: (N, 3) the same points located in the camera frame, metres.
        ransac_threshold: a pair whose residual exceeds this (metres) is an outlier; None
            fits all pairs. RANSAC draws minimal sets of 4, keeps the largest consensus and
            refits on it.
        min_points, min_thickness: see :func:`check_spread` (applied to the pairs used).

    Raises:
        CalibrationError: degenerate sets (before and after outlier rejection).
    """
    base, cam = _points(base, "base points"), _points(cam, "camera points")
    if base.shape != cam.shape:
        raise ShapeError(f"base and camera points differ in shape: {base.shape} vs {cam.shape}")
    check_spread(base, min_points, min_thickness)
    inl = np.ones(len(base), bool)
    if ransac_threshold is not None:
        if not ransac_threshold > 0:
            raise CalibrationError(f"ransac_threshold must be > 0 metres, got {ransac_threshold}")
        rng = np.random.default_rng(seed)
        best = (-1, np.inf)
        for _ in range(int(iterations)):
            idx = rng.choice(len(base), 4, replace=False)
            if np.linalg.svd(base[idx] - base[idx].mean(0), compute_uv=False)[1] < 1e-3:
                continue
            res = _residuals(fit_rigid(base[idx], cam[idx]), base, cam)
            mask = res < ransac_threshold
            score = (int(mask.sum()), float(np.sum(res[mask] ** 2)))
            if score[0] > best[0] or (score[0] == best[0] and score[1] < best[1]):
                best, inl = score, mask
        for _ in range(3):   # refit on the consensus until it settles
            new = _residuals(fit_rigid(base[inl], cam[inl]), base, cam) < ransac_threshold
            if new.sum() < 3 or np.array_equal(new, inl):
                break
            inl = new
        try:
            check_spread(base[inl], min_points, min_thickness)
        except CalibrationError as exc:
            raise CalibrationError(f"after rejecting {int((~inl).sum())} outlier pair(s) "
                                   f"(> {ransac_threshold * 1000:.1f} mm): {exc}") from None
    T = fit_rigid(base[inl], cam[inl])
    res = _residuals(T, base, cam)
    return HandEyeFit(T, res, inl, float(np.sqrt(np.mean(res[inl] ** 2))), float(res[inl].max()))


def transform_error(T, T_ref) -> tuple[float, float]:
    """How far the rigid ``T`` (4, 4) lies from ``T_ref``: (rotation angle in degrees,
    translation distance in metres)."""
    T, T_ref = np.asarray(T, np.float64), np.asarray(T_ref, np.float64)
    c = (np.trace(T[:3, :3].T @ T_ref[:3, :3]) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c)))), float(np.linalg.norm(T[:3, 3] - T_ref[:3, 3]))


def write_transform(path: str | os.PathLike, fit: HandEyeFit | np.ndarray, note: str = "") -> None:
    """Write ``T_base_cam`` as YAML (key ``T``, plus the fit's figures), atomically; read it
    back with :func:`rapnet.arm.cell.load_transform`."""
    T = fit.T_base_cam if isinstance(fit, HandEyeFit) else np.asarray(fit, np.float64)
    doc: dict[str, Any] = {"frame": "T_base_cam: p_base = T p_cam (metres)",
                           "T": [[float(v) for v in row] for row in T]}
    if isinstance(fit, HandEyeFit):
        doc.update(pairs=int(len(fit.inliers)), inliers=int(fit.inliers.sum()),
                   rms_mm=round(fit.rms * 1000, 4), max_mm=round(fit.max * 1000, 4))
    if note:
        doc["note"] = note
    atomic_write_text(path, yaml.safe_dump(doc, sort_keys=False))


def read_pairs_csv(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """(base, cam) (N, 3) metres from a CSV in millimetres with a header naming
    ``x_base,y_base,z_base,x_cam,y_cam,z_cam`` (any order; other columns ignored)."""
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise FormatError(f"pairs file {p} not found")
    with open(p, newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in CSV_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise FormatError(f"{p}: missing column(s) {', '.join(missing)}; expected a header "
                              f"{','.join(CSV_COLUMNS)} (millimetres)")
        rows = []
        for k, row in enumerate(reader, start=2):
            try:
                rows.append([float(row[c]) for c in CSV_COLUMNS])
            except (TypeError, ValueError):
                raise FormatError(f"{p}:{k}: expected six numbers (mm), got {row}") from None
    a = np.asarray(rows, np.float64).reshape(-1, 6) / 1000.0
    return a[:, :3], a[:, 3:]


def write_pairs_csv(path: str | os.PathLike, base, cam) -> None:
    """Write pairs (metres in, millimetres out) atomically, in the :func:`read_pairs_csv` layout."""
    base, cam = _points(base, "base points"), _points(cam, "camera points")
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(CSV_COLUMNS)
    for b, c in zip(base * 1000, cam * 1000):
        w.writerow([f"{v:.4f}" for v in (*b, *c)])
    atomic_write_text(path, buf.getvalue())


def T_base_tool(arm: ArmModel, q, tool: Optional[str] = None) -> np.ndarray:
    """The tool frame (4, 4) in the base frame at joints ``q``: origin at the tool point,
    z up like the base's (the flange stays vertical), turned by the tool yaw about z."""
    p, yaw = fk(arm, q, tool=tool)
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = p
    return T


def T_base_cam_on_arm(arm: ArmModel, q, T_tool_cam, tool: Optional[str] = None) -> np.ndarray:
    """A camera on the arm: ``T_base_cam(q) = T_base_tool(q) . T_tool_cam``."""
    T_tool_cam = np.asarray(T_tool_cam, np.float64)
    if T_tool_cam.shape != (4, 4):
        raise ShapeError(f"T_tool_cam must be 4x4, got {T_tool_cam.shape}")
    return T_base_tool(arm, q, tool) @ T_tool_cam


def spread_points(arm: ArmModel, centre, half_size, n: int = 12, tool: Optional[str] = None,
                  grid: int = 7) -> np.ndarray:
    """``n`` reachable base-frame points (n, 3), metres, spread over a box (centre (3,),
    half-size (3,)): a grid of candidates, kept where IK reaches, chosen farthest-first."""
    from rapnet.arm.workspace import reachable

    c, h = np.asarray(centre, np.float64), np.asarray(half_size, np.float64)
    axes = [np.linspace(c[i] - h[i], c[i] + h[i], grid if h[i] > 0 else 1) for i in range(3)]
    cand = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    cand = cand[reachable(arm, cand, tool=tool)]
    if len(cand) < n:
        raise UnreachableError(f"only {len(cand)} reachable points in the box {c} +- {h} m; need {n}: "
                               "move or shrink the box (see `rapnet arm workspace --plot`)")
    chosen = [int(np.argmax(np.linalg.norm(cand - c, axis=1)))]
    d = np.linalg.norm(cand - cand[chosen[0]], axis=1)
    while len(chosen) < n:
        k = int(np.argmax(d))
        chosen.append(k)
        d = np.minimum(d, np.linalg.norm(cand - cand[k], axis=1))
    return cand[chosen]


@dataclass
class PairSet:
    """Collected pairs (metres) and the points that gave none, with the reason."""

    base: np.ndarray
    cam: np.ndarray
    skipped: list[tuple[np.ndarray, str]] = field(default_factory=list)


def collect_pairs(driver, locate: Callable[[Any], Optional[Sequence[float]]], points,
                  grab: Callable[[], Any] = lambda: None, yaw: float = 0.0,
                  progress: bool = False, marker=None) -> PairSet:
    """Drive the tool to each point, grab images, locate the tool in the camera frame.

    Args:
        driver: a connected :class:`rapnet.arm.driver.ArmDriver`.
        locate: ``locate(images) -> (3,)`` the tool (marker) in the camera frame, metres,
            or None (or a RapnetError) when it is not found; that point is skipped.
        points: (N, 3) base-frame targets, e.g. from :func:`spread_points`.
        grab: returns the images ``locate`` reads (called once the arm has arrived).
        marker: (3,) the located point in the tool frame (metres, e.g. ``Tool.marker``);
            None: the tool point itself. ``points`` are tool-point targets either way.

    The base-frame point of each pair is FK of the joints the arm reports after the move
    (plus the marker's offset turned by the tool yaw), not the commanded target. Any driver error stops the arm and propagates.
    """
    pts = _points(points, "points")
    base, cam, skipped = [], [], []
    it = pts
    if progress:
        from tqdm import tqdm

        it = tqdm(pts, desc="hand-eye points", unit="pt")
    for p in it:
        try:
            driver.move_to(p, yaw)
        except UnreachableError as exc:
            skipped.append((p, f"unreachable: {exc}"))
            continue
        except BaseException:
            driver.emergency_stop()
            raise
        pb, tool_yaw = driver.pose()
        if marker is not None:
            c, s = math.cos(tool_yaw), math.sin(tool_yaw)
            m = np.asarray(marker, np.float64).reshape(3)
            pb = np.asarray(pb, np.float64) + [c * m[0] - s * m[1], s * m[0] + c * m[1], m[2]]
        try:
            pc = locate(grab())
        except RapnetError as exc:
            skipped.append((p, f"not located: {exc}"))
            continue
        if pc is None or not np.all(np.isfinite(np.asarray(pc, np.float64))):
            skipped.append((p, "not located"))
            continue
        base.append(pb)
        cam.append(np.asarray(pc, np.float64).reshape(3))
    return PairSet(np.asarray(base).reshape(-1, 3), np.asarray(cam).reshape(-1, 3), skipped)
