"""A calibration report a person can act on: table, JSON, and an optional picture.

It gives the per-view reprojection error (outliers marked), how much of each image the
corners covered (fraction of a grid of cells hit), the rectified epipolar error (RMS of
the row differences of corresponding corners), the focal length and baseline found, and
advice where something looks wrong.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from typing import Optional, Sequence

import cv2
import numpy as np

from rapnet.calib.calibrate import StereoResult
from rapnet.calib.rectify import epipolar_rms
from rapnet.io.atomic import atomic_path, atomic_write_text

__all__ = ["ViewRow", "CalibrationReport", "coverage", "build_report", "save_report_json", "plot_report"]


def coverage(corners: Sequence[np.ndarray], image_size: tuple[int, int], cells: tuple[int, int] = (8, 6)) -> tuple[float, np.ndarray]:
    """Fraction of a ``cells`` = (nx, ny) grid over the image hit by at least one corner.

    Returns:
        (fraction in [0, 1], int (ny, nx) corner counts per cell).
    """
    w, h = image_size
    nx, ny = cells
    counts = np.zeros((ny, nx), np.int64)
    for c in corners:
        ix = np.clip((c[:, 0] / w * nx).astype(int), 0, nx - 1)
        iy = np.clip((c[:, 1] / h * ny).astype(int), 0, ny - 1)
        np.add.at(counts, (iy, ix), 1)
    return float((counts > 0).mean()), counts


@dataclass
class ViewRow:
    """One view of the report: reprojection RMS (px) per camera and rectified row error."""

    name: str
    left_px: float
    right_px: float
    epipolar_px: float
    outlier: bool


@dataclass
class CalibrationReport:
    """Figures of a stereo calibration (pixels, metres, degrees)."""

    image_size: tuple[int, int]
    n_views: int
    rms_px: float
    mono_rms_px: tuple[float, float]
    epipolar_rms_px: float
    focal_px: float
    baseline_m: float
    fx_left: float
    fy_left: float
    fx_right: float
    fy_right: float
    rotation_deg: float
    coverage_left: float
    coverage_right: float
    views: list[ViewRow]
    outliers: list[str] = field(default_factory=list)
    dropped: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    advice: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)

    def format_table(self) -> str:
        """The report as plain text: a per-view table, then the summary and advice."""
        lines = [f"{'view':<28} {'left px':>8} {'right px':>9} {'epi px':>7}  flag"]
        for v in self.views:
            lines.append(f"{v.name[:28]:<28} {v.left_px:8.3f} {v.right_px:9.3f} {v.epipolar_px:7.3f}  "
                         f"{'OUTLIER' if v.outlier else ''}")
        for name, why in self.skipped.items():
            lines.append(f"{name[:28]:<28} {'-':>8} {'-':>9} {'-':>7}  skipped: {why}")
        for name in self.dropped:
            lines.append(f"{name[:28]:<28} {'-':>8} {'-':>9} {'-':>7}  dropped as outlier")
        lines += [
            "",
            f"views used            {self.n_views} (image {self.image_size[0]}x{self.image_size[1]})",
            f"reprojection RMS      {self.rms_px:.3f} px stereo; mono left {self.mono_rms_px[0]:.3f}, "
            f"right {self.mono_rms_px[1]:.3f}",
            f"rectified epipolar    {self.epipolar_rms_px:.3f} px RMS",
            f"focal (rectified)     {self.focal_px:.2f} px  (left fx {self.fx_left:.2f} fy {self.fy_left:.2f}; "
            f"right fx {self.fx_right:.2f} fy {self.fy_right:.2f})",
            f"baseline              {self.baseline_m * 1000:.2f} mm; cameras rotated {self.rotation_deg:.2f} deg",
            f"coverage (8x6 cells)  left {self.coverage_left:.0%}, right {self.coverage_right:.0%}",
        ]
        lines += [f"advice: {a}" for a in self.advice]
        return "\n".join(lines)


def _advice(rep: CalibrationReport) -> list[str]:
    out = []
    if rep.outliers:
        out.append(f"views {', '.join(rep.outliers)} stand out; re-run with --drop-outliers or retake them")
    if min(rep.coverage_left, rep.coverage_right) < 0.6:
        out.append("the corners cover little of the image; add views with the board near the image "
                   "corners and edges (distortion is fitted only where corners were seen)")
    if rep.rms_px > 1.0:
        out.append("reprojection error above 1 px: check focus, motion blur, that the board is flat "
                   "and that --square is right")
    if rep.epipolar_rms_px > 0.5:
        out.append("rectified rows disagree by more than 0.5 px; matching will suffer - recalibrate")
    if rep.n_views < 10:
        out.append(f"only {rep.n_views} views; 15-30 views at varied tilts give a steadier fit")
    return out


def build_report(res: StereoResult, cells: tuple[int, int] = (8, 6)) -> CalibrationReport:
    """Assemble the report of a calibration result."""
    c = res.calib
    epi, epi_views = epipolar_rms(c, res.corners_left, res.corners_right)
    cov_l, _ = coverage(res.corners_left, c.image_size, cells)
    cov_r, _ = coverage(res.corners_right, c.image_size, cells)
    angle = float(np.degrees(np.linalg.norm(cv2.Rodrigues(c.R)[0])))
    views = [ViewRow(n, float(e[0]), float(e[1]), float(ev), n in res.outliers)
             for n, e, ev in zip(res.names, res.per_view_px, epi_views)]
    rep = CalibrationReport(
        image_size=tuple(c.image_size), n_views=len(res.names), rms_px=res.rms_px,
        mono_rms_px=tuple(res.mono_rms_px), epipolar_rms_px=epi, focal_px=c.focal_px,
        baseline_m=c.baseline_m, fx_left=float(c.K1[0, 0]), fy_left=float(c.K1[1, 1]),
        fx_right=float(c.K2[0, 0]), fy_right=float(c.K2[1, 1]), rotation_deg=angle,
        coverage_left=cov_l, coverage_right=cov_r, views=views, outliers=list(res.outliers),
        dropped=list(res.dropped), skipped=dict(res.skipped))
    rep.advice = _advice(rep)
    return rep


def save_report_json(path: str | os.PathLike, rep: CalibrationReport) -> None:
    """Write the report as JSON, atomically."""
    atomic_write_text(path, json.dumps(rep.to_dict(), indent=1) + "\n")


def plot_report(path: str | os.PathLike, res: StereoResult, rectified_pair: Optional[tuple[np.ndarray, np.ndarray]] = None,
                cells: tuple[int, int] = (8, 6)) -> None:
    """Save a picture: corner coverage per camera, and optionally a rectified pair with
    horizontal lines (epipolar lines after rectification), atomically (PNG by suffix)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w, h = res.calib.image_size
    rows = 2 if rectified_pair is not None else 1
    fig = plt.figure(figsize=(10, 3.8 * rows))
    grid = fig.add_gridspec(rows, 2)
    top = (fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1]))
    for ax, corners, side in ((top[0], res.corners_left, "left"), (top[1], res.corners_right, "right")):
        frac, counts = coverage(corners, (w, h), cells)
        ax.imshow(counts > 0, extent=(0, w, h, 0), cmap="Greens", vmin=0, vmax=1.5, alpha=0.6)
        for c in corners:
            ax.plot(c[:, 0], c[:, 1], ".", ms=2)
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        ax.set_title(f"{side}: corners cover {frac:.0%} of {cells[0]}x{cells[1]} cells")
    if rectified_pair is not None:
        pair = np.hstack([np.atleast_3d(rectified_pair[0])[:, :, 0], np.atleast_3d(rectified_pair[1])[:, :, 0]])
        ax = fig.add_subplot(grid[1, :])
        ax.imshow(pair, cmap="gray")
        for y in np.linspace(0, h - 1, 16):
            ax.axhline(y, color="lime", lw=0.5)
        ax.set_title("rectified pair: corresponding points must lie on the same line")
        ax.axis("off")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=os.path.splitext(str(path))[1].lstrip(".") or "png", dpi=100)
    plt.close(fig)
