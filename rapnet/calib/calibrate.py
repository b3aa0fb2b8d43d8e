"""Mono and stereo calibration from checkerboard views.

The flow: :func:`detect_views` finds the corners of every left/right view (and fails
early, naming views, on bad input), :func:`calibrate_stereo` calibrates each camera
alone (``cv2.calibrateCameraExtended``), refines both jointly with the extrinsics
(``cv2.stereoCalibrateExtended``), flags views whose reprojection error stands out, and
optionally drops them and calibrates again; the rectification (R1 R2 P1 P2 Q) comes
from :func:`rapnet.calib.rectify.stereo_rectify`.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import cv2
import numpy as np
from tqdm import tqdm

from rapnet.calib.corners import Board, board_size_hint, check_views_consistent, detect_corners, orient_like
from rapnet.calib.rectify import stereo_rectify
from rapnet.errors import CalibrationError, ConfigError, FormatError, ShapeError
from rapnet.types import StereoCalibration

__all__ = ["CalibrationOptions", "ViewDetections", "StereoResult", "read_views", "detect_views",
           "calibrate_mono", "calibrate_stereo", "flag_outliers"]

_CRIT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-10)


@dataclass(frozen=True)
class CalibrationOptions:
    """Settings of a stereo calibration.

    Attributes:
        corner_method: ``auto``, ``classic`` or ``sb`` (see :func:`detect_corners`).
        fix_k3: keep k3 = 0 (five-coefficient model with k3 fixed; wise below ~20 views).
        rational: use the 8-coefficient rational model (wide-angle lenses; many views).
        alpha: stereoRectify's free scaling, 0 (only valid pixels) .. 1 (all pixels).
        outlier_factor: a view is an outlier above ``outlier_factor`` x the median error ...
        outlier_floor_px: ... and above this many pixels RMS.
        min_views: fewest usable view pairs accepted.
    """

    corner_method: str = "auto"
    fix_k3: bool = True
    rational: bool = False
    alpha: float = 0.0
    outlier_factor: float = 2.0
    outlier_floor_px: float = 0.3
    min_views: int = 4

    def __post_init__(self) -> None:
        if self.corner_method not in ("auto", "classic", "sb"):
            raise ConfigError(f"corner_method must be auto, classic or sb, got {self.corner_method!r}")
        if not (0.0 <= self.alpha <= 1.0 or self.alpha == -1.0):
            raise ConfigError(f"alpha must be in [0, 1] (or -1 for OpenCV's default), got {self.alpha}")
        if self.outlier_factor <= 1.0:
            raise ConfigError(f"outlier_factor must be > 1, got {self.outlier_factor}")
        if self.outlier_floor_px < 0 or self.min_views < 3:
            raise ConfigError(f"need outlier_floor_px >= 0 and min_views >= 3, got "
                              f"{self.outlier_floor_px}, {self.min_views}")

    @property
    def flags(self) -> int:
        f = 0
        if self.rational:
            f |= cv2.CALIB_RATIONAL_MODEL
        elif self.fix_k3:
            f |= cv2.CALIB_FIX_K3
        return f


@dataclass
class ViewDetections:
    """Corners found in paired views; ``None`` where the board was not found."""

    names: list[str]
    left: list[Optional[np.ndarray]]
    right: list[Optional[np.ndarray]]
    image_size: tuple[int, int]

    @property
    def usable(self) -> list[int]:
        """Indices of views with corners in both cameras."""
        return [i for i, (a, b) in enumerate(zip(self.left, self.right)) if a is not None and b is not None]

    def skipped(self) -> dict[str, str]:
        """View name -> why it is not used."""
        out = {}
        for n, a, b in zip(self.names, self.left, self.right):
            if a is None or b is None:
                side = "both cameras" if a is None and b is None else ("left" if a is None else "right")
                out[n] = f"board not found in {side}"
        return out


@dataclass
class StereoResult:
    """A stereo calibration and what a person needs to judge it.

    Attributes:
        calib: calibration with rectification (R1 R2 P1 P2 Q) filled in.
        rms_px: overall RMS reprojection error of the stereo fit (pixels).
        mono_rms_px: (left, right) RMS of the single-camera fits.
        names: names of the views used, in order.
        per_view_px: float (N, 2) RMS reprojection error per used view (left, right).
        corners_left, corners_right: the corners of the used views, (M, 2) each.
        outliers: names of the used views flagged as outliers.
        dropped: names of views dropped as outliers before the final fit.
        skipped: view name -> reason, for views without corners.
    """

    calib: StereoCalibration
    rms_px: float
    mono_rms_px: tuple[float, float]
    names: list[str]
    per_view_px: np.ndarray
    corners_left: list[np.ndarray]
    corners_right: list[np.ndarray]
    outliers: list[str] = field(default_factory=list)
    dropped: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)


def read_views(pattern: str, gray: bool = True) -> tuple[list[str], list[np.ndarray]]:
    """Read the images matching a glob pattern (sorted by name).

    Returns:
        (paths, images): images as uint8 (H, W) when ``gray``.
    """
    paths = sorted(glob.glob(os.path.expanduser(pattern)))
    if not paths:
        raise FormatError(f"no files match {pattern!r}; quote the pattern so the shell does not expand it")
    imgs = []
    for p in paths:
        img = cv2.imread(p, cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_COLOR)
        if img is None:
            raise FormatError(f"cannot decode image {p} (truncated or not an image)")
        imgs.append(img)
    return paths, imgs


def _check_inputs(left: Sequence[np.ndarray], right: Sequence[np.ndarray], names: Sequence[str]) -> None:
    if len(left) != len(right):
        raise ShapeError(
            f"{len(left)} left views but {len(right)} right views; each left view needs the "
            f"right view taken at the same moment (same sorted order)"
        )
    if not left:
        raise CalibrationError("no calibration views given")
    for n, a, b in zip(names, left, right):
        if a.shape[:2] != b.shape[:2]:
            raise ShapeError(
                f"view {n}: left is {a.shape[1]}x{a.shape[0]}, right is {b.shape[1]}x{b.shape[0]}; "
                f"both cameras must deliver the same resolution"
            )
    check_views_consistent(list(names), [a.shape for a in left])


def detect_views(left: Sequence[np.ndarray], right: Sequence[np.ndarray], board: Board,
                 names: Optional[Sequence[str]] = None, method: str = "auto",
                 progress: bool = False) -> ViewDetections:
    """Detect the board in every pair of views.

    Raises:
        ShapeError: different numbers of views, or views of different sizes.
        CalibrationError: the board was found in no view at all (the message names the
            views and, where another board size is found, suggests it).
    """
    names = list(names) if names is not None else [f"view{i:03d}" for i in range(len(left))]
    if len(names) != len(left):
        raise ShapeError(f"{len(names)} names for {len(left)} views")
    _check_inputs(left, right, names)
    found_l, found_r = [], []
    for a, b in tqdm(list(zip(left, right)), desc="corners", unit="pair", disable=not progress):
        cl = detect_corners(a, board, method)
        cr = detect_corners(b, board, method)
        if cl is not None and cr is not None:
            cr = orient_like(cl, cr)
        found_l.append(cl)
        found_r.append(cr)
    h, w = left[0].shape[:2]
    det = ViewDetections(names, found_l, found_r, (w, h))
    if not det.usable:
        shown = ", ".join(names[:6]) + (" ..." if len(names) > 6 else "")
        hint = next((h for h in (board_size_hint(v, board) for v in left[:3]) if h), None)
        raise CalibrationError(
            f"no {board.cols}x{board.rows} checkerboard found in both cameras of any view ({shown}). "
            + (hint + "." if hint else "Check --board (inner corners, e.g. 9x6 for a board of 10x7 "
               "squares), that the whole board with its white border is in view, and the lighting.")
        )
    return det


def calibrate_mono(obj: list[np.ndarray], pts: list[np.ndarray], image_size: tuple[int, int],
                   flags: int = cv2.CALIB_FIX_K3) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """Calibrate one camera.

    Returns:
        (K (3, 3), D (k,), rms_px, per_view_px (N,)).
    """
    out = cv2.calibrateCameraExtended(
        [o.reshape(-1, 1, 3) for o in obj], [p.reshape(-1, 1, 2) for p in pts], tuple(image_size),
        None, None, flags=flags, criteria=_CRIT)
    rms, K, D, _rv, _tv, _si, _se, per_view = out
    return K, D.ravel(), float(rms), np.asarray(per_view, np.float64).ravel()


def flag_outliers(per_view_px: np.ndarray, factor: float, floor_px: float) -> np.ndarray:
    """Boolean (N,) mask of views whose error (worse camera) exceeds ``factor`` x the
    median and ``floor_px``."""
    worst = np.asarray(per_view_px, np.float64).reshape(len(per_view_px), -1).max(axis=1)
    return (worst > factor * np.median(worst)) & (worst > floor_px)


def _fit(board: Board, cl: list[np.ndarray], cr: list[np.ndarray], image_size, opts: CalibrationOptions):
    obj = [board.object_points()] * len(cl)
    K1, D1, rms1, _ = calibrate_mono(obj, cl, image_size, opts.flags)
    K2, D2, rms2, _ = calibrate_mono(obj, cr, image_size, opts.flags)
    flags = opts.flags | cv2.CALIB_USE_INTRINSIC_GUESS
    out = cv2.stereoCalibrateExtended(
        [o.reshape(-1, 1, 3) for o in obj], [p.reshape(-1, 1, 2) for p in cl],
        [p.reshape(-1, 1, 2) for p in cr], K1, D1, K2, D2, tuple(image_size),
        np.eye(3), np.zeros((3, 1)), flags=flags, criteria=_CRIT)
    rms, K1, D1, K2, D2, R, T = out[:7]
    per_view = np.asarray(out[-1], np.float64).reshape(len(cl), 2)
    calib = StereoCalibration(K1, D1.ravel(), K2, D2.ravel(), R, T.ravel(), tuple(image_size))
    return calib, float(rms), (rms1, rms2), per_view


def calibrate_stereo(det: ViewDetections, board: Board, options: CalibrationOptions = CalibrationOptions(),
                     drop_outliers: bool = False) -> StereoResult:
    """Calibrate a stereo rig from detected corners and rectify it.

    Args:
        det: corners from :func:`detect_views`.
        board: the board (its square size sets the metric scale of T).
        options: model and outlier settings.
        drop_outliers: drop the worst flagged view and calibrate again, until no view
            is flagged.

    Raises:
        CalibrationError: fewer than ``options.min_views`` usable views, or a rig that
            cannot be rectified for horizontal matching.
    """
    idx = det.usable
    if len(idx) < options.min_views:
        raise CalibrationError(
            f"only {len(idx)} views show the board in both cameras (need {options.min_views}); "
            f"skipped: {det.skipped()}. Take more views with the board filling much of both images"
        )
    names = [det.names[i] for i in idx]
    cl = [det.left[i] for i in idx]
    cr = [det.right[i] for i in idx]
    calib, rms, mono, per_view = _fit(board, cl, cr, det.image_size, options)
    mask = flag_outliers(per_view, options.outlier_factor, options.outlier_floor_px)
    dropped: list[str] = []
    # One bad view pulls the fit and inflates its neighbours' errors: drop the worst
    # flagged view only, refit, and look again.
    while drop_outliers and mask.any():
        if len(names) - 1 < options.min_views:
            raise CalibrationError(
                f"dropping outlier views would leave fewer than {options.min_views}; take more views "
                f"(already dropped: {dropped})")
        worst = int(np.argmax(np.where(mask, per_view.max(axis=1), -1.0)))
        dropped.append(names.pop(worst))
        cl.pop(worst)
        cr.pop(worst)
        calib, rms, mono, per_view = _fit(board, cl, cr, det.image_size, options)
        mask = flag_outliers(per_view, options.outlier_factor, options.outlier_floor_px)
    calib = stereo_rectify(calib, alpha=options.alpha)
    return StereoResult(calib, rms, mono, names, per_view, cl, cr,
                        outliers=[n for n, m in zip(names, mask) if m], dropped=dropped,
                        skipped=det.skipped())


def view_names(paths: Sequence[str]) -> list[str]:
    """Short names of view files (file names; parent folder added where names clash)."""
    base = [Path(p).name for p in paths]
    if len(set(base)) == len(base):
        return base
    return [str(Path(p).parent.name + "/" + Path(p).name) for p in paths]


__all__.append("view_names")
