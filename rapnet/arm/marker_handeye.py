"""Hand-eye with the tool's marker: drive, see, fit -- the cell calibrates itself.

The arm carries a coloured sphere at a known offset from its tool point (``marker_mm`` and
``marker_diameter_mm`` in the tool entry of the arm config). :func:`calibrate_marker`
drives the tool to well-spread, non-coplanar points (:func:`rapnet.arm.handeye.spread_points`
in :func:`work_box`), locates the sphere by stereo at each
(:func:`rapnet.perception.marker.locate_marker`), pairs it with its FK position, and fits
``T_base_cam`` with RANSAC. :func:`sim_handeye` does this in the simulated cell and scores
the fit against the simulated mount's truth.

The same runs on a real cell with its driver and cameras: ``grab`` returns a rectified
:class:`~rapnet.types.StereoPair`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

from rapnet.arm.cell import Cell
from rapnet.arm.handeye import HandEyeFit, PairSet, collect_pairs, fit_handeye, spread_points, transform_error
from rapnet.errors import CalibrationError, ConfigError

__all__ = ["work_box", "calibrate_marker", "SimHandEye", "sim_handeye"]


def work_box(cell: Cell, tool_heights=(0.04, 0.12), fraction: float = 0.8) -> tuple[np.ndarray, np.ndarray]:
    """Centre (3,) and half-size (3,) metres of the box the tool visits: over the tray,
    ``fraction`` of its inner size, tool heights ``tool_heights`` (above the tray walls)."""
    lo, hi = (float(v) for v in tool_heights)
    if not 0 < lo < hi:
        raise ConfigError(f"hand-eye tool heights: expected 0 < low < high metres, got {tool_heights}")
    c = np.array([cell.tray_centre[0], cell.tray_centre[1], cell.tray_centre[2] + (lo + hi) / 2])
    h = np.array([fraction * cell.tray_inner[0] / 2, fraction * cell.tray_inner[1] / 2, (hi - lo) / 2])
    return c, h


def calibrate_marker(driver, grab: Callable[[], Any], points, marker_config=None,
                     ransac_threshold: Optional[float] = 0.002, seed: int = 0,
                     progress: bool = False) -> tuple[HandEyeFit, PairSet]:
    """Drive the tool to ``points``, locate its marker in each stereo pair, fit ``T_base_cam``.

    Args:
        driver: a connected arm driver whose tool has a marker.
        grab: returns a rectified :class:`~rapnet.types.StereoPair` (with its calibration).
        points: (N, 3) tool-point targets in the base frame, metres (N >= 6).
        marker_config: a :class:`~rapnet.perception.marker.MarkerConfig` (default: the shipped one).
        ransac_threshold: outlier residual, metres (None: fit every pair).

    Returns:
        The fit and the pairs (with the points skipped and why).

    Raises:
        ConfigError: the tool has no marker. CalibrationError: too few points located (the
        message lists why the first ones failed), or a degenerate set.
    """
    from rapnet.perception.marker import load_marker_config, locate_marker

    tool = driver.arm.tool(driver.tool)
    if tool.marker is None:
        raise ConfigError(f"tool {driver.tool!r} of arm {driver.arm.name} has no marker: give it marker_mm and "
                          "marker_diameter_mm in the arm config")
    cfg = marker_config if marker_config is not None else load_marker_config()

    def locate(pair):
        return locate_marker(pair.left, pair.right, pair.calibration, tool.marker_radius, cfg).centre_cam_m

    pairs = collect_pairs(driver, locate, points, grab=grab, progress=progress, marker=tool.marker)
    if len(pairs.base) < 6:
        why = "; ".join(f"({p[0] * 1000:.0f}, {p[1] * 1000:.0f}, {p[2] * 1000:.0f}) mm: {r}" for p, r in pairs.skipped[:3])
        raise CalibrationError(f"the marker was located at only {len(pairs.base)} of {len(points)} points "
                               f"(hand-eye needs 6): {why}")
    return fit_handeye(pairs.base, pairs.cam, ransac_threshold=ransac_threshold, seed=seed), pairs


@dataclass
class SimHandEye:
    """A hand-eye run in the simulated cell: the fit, its pairs, the points driven to and the
    error of the fit against the simulated mount (rotation degrees, translation metres)."""

    fit: HandEyeFit
    pairs: PairSet
    points: np.ndarray
    T_true: np.ndarray
    rot_err_deg: float
    trans_err_m: float


def sim_handeye(n: int = 12, seed: int = 0, sim=None, rig=None, cell=None, bricks: Optional[int] = None,
                ransac_threshold: Optional[float] = 0.002, progress: bool = False) -> SimHandEye:
    """Calibrate the simulated cell's camera mount from its arm's marker, scored against truth.

    Args:
        n: points to drive to (>= 6).
        seed: the scene's seed; it also shifts the point set (by up to 10 mm) and seeds RANSAC.
        sim: a :class:`rapnet.sim.SimCell` to use (else one is built from ``rig``, ``cell``,
            ``bricks``, ``seed`` and closed after).
        ransac_threshold: outlier residual, metres.

    The arm goes back to the cell's view pose afterwards.
    """
    from rapnet.arm.driver import make_driver
    from rapnet.sim import SimCell

    if n < 6:
        raise CalibrationError(f"hand-eye needs at least 6 points, got {n}")
    own = sim is None
    sim = sim if sim is not None else SimCell(cell=cell, rig=rig, seed=seed, bricks=bricks)
    try:
        centre, half = work_box(sim.cell)
        centre = centre + np.random.default_rng(seed).uniform(-0.01, 0.01, 3)
        points = spread_points(sim.cell.arm, centre, half, n=n, tool=sim.tool_name)
        driver = make_driver("sim", sim.cell.arm, cell=sim, tool=sim.tool_name)
        driver.connect()
        try:
            fit, pairs = calibrate_marker(driver, sim.capture, points, ransac_threshold=ransac_threshold,
                                          seed=seed, progress=progress)
            driver.move_joints(sim.cell.view_pose)
        finally:
            driver.disconnect()
        T_true = sim.T_base_cam
        deg, m = transform_error(fit.T_base_cam, T_true)
        return SimHandEye(fit, pairs, points, T_true, deg, m)
    finally:
        if own:
            sim.close()
