"""Rig planning: choose the baseline from the depth range and the depth resolution wanted.

For a rectified rig of focal length f (pixels) and baseline T (metres), a point at depth
z has disparity ``d = f T / z``; one disparity step ``dd`` is a depth step
``dz = z^2 / (f T) * dd``. The planner tabulates, per baseline, the disparity range over
[z_min, z_max] and the depth step at z_min and z_max for 1 px and for the matcher's
subpixel accuracy, and plots dz(z).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from rapnet.errors import ValueRangeError
from rapnet.io.atomic import atomic_path

__all__ = ["PlanRow", "focal_from_hfov", "depth_step", "plan_rig", "format_plan", "plot_plan", "parse_range"]


@dataclass(frozen=True)
class PlanRow:
    """One baseline of a plan (metres, pixels).

    Attributes:
        baseline_m: the baseline.
        d_min, d_max: disparities at z_max and z_min.
        ndisp: disparities to search, ceil(d_max) - floor(d_min) + 1.
        dz_near_1px, dz_far_1px: depth step of 1 px at z_min and z_max.
        dz_near_sub, dz_far_sub: depth step of the subpixel accuracy at z_min and z_max.
        overlap_m: nearest depth seen by both cameras (the whole width shared at d = width).
    """

    baseline_m: float
    d_min: float
    d_max: float
    ndisp: int
    dz_near_1px: float
    dz_far_1px: float
    dz_near_sub: float
    dz_far_sub: float
    overlap_m: float


def focal_from_hfov(hfov_deg: float, width: int) -> float:
    """Focal length in pixels of a pinhole with horizontal field of view ``hfov_deg``."""
    if not 1.0 < hfov_deg < 179.0:
        raise ValueRangeError(f"hfov must be in (1, 179) degrees, got {hfov_deg}")
    if width <= 0:
        raise ValueRangeError(f"width must be positive pixels, got {width}")
    return (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)


def depth_step(z, focal_px: float, baseline_m: float, disp_step: float = 1.0):
    """Depth step (metres) at depth z for a disparity step: dz = z^2 / (f T) * dd.

    >>> round(depth_step(0.5, 500.0, 0.1, 1.0), 4)
    0.005
    """
    dz = np.asarray(z, np.float64) ** 2 / (focal_px * baseline_m) * disp_step
    return dz if np.ndim(z) else float(dz)


def plan_rig(hfov_deg: float, width: int, z_range: tuple[float, float], baselines: Sequence[float],
             subpixel: float = 0.25) -> tuple[float, list[PlanRow]]:
    """Tabulate disparity ranges and depth steps per baseline.

    Args:
        hfov_deg: horizontal field of view, degrees.
        width: image width, pixels.
        z_range: (z_min, z_max) working depths, metres.
        baselines: candidate baselines, metres (> 0).
        subpixel: the matcher's disparity accuracy, pixels (> 0).

    Returns:
        (focal_px, rows).
    """
    z_min, z_max = z_range
    if not 0 < z_min < z_max:
        raise ValueRangeError(f"need 0 < z_min < z_max metres, got {z_min}:{z_max}")
    if not subpixel > 0:
        raise ValueRangeError(f"subpixel accuracy must be positive pixels, got {subpixel}")
    if not baselines or min(baselines) <= 0:
        raise ValueRangeError(f"baselines must be positive metres, got {list(baselines)}")
    f = focal_from_hfov(hfov_deg, width)
    rows = []
    for b in baselines:
        d_min, d_max = f * b / z_max, f * b / z_min
        rows.append(PlanRow(
            baseline_m=float(b), d_min=d_min, d_max=d_max,
            ndisp=int(math.ceil(d_max - 1e-9) - math.floor(d_min + 1e-9) + 1),
            dz_near_1px=depth_step(z_min, f, b), dz_far_1px=depth_step(z_max, f, b),
            dz_near_sub=depth_step(z_min, f, b, subpixel), dz_far_sub=depth_step(z_max, f, b, subpixel),
            overlap_m=f * b / width))
    return f, rows


def format_plan(focal_px: float, rows: Sequence[PlanRow], z_range: tuple[float, float], subpixel: float,
                width: int) -> str:
    """The plan as a text table (millimetres for depth steps and baselines)."""
    z0, z1 = z_range
    head = (f"focal {focal_px:.1f} px, depth {z0:g}-{z1:g} m, subpixel {subpixel:g} px\n"
            f"{'baseline mm':>11} {'d_min':>7} {'d_max':>7} {'ndisp':>6} "
            f"{'dz@zmin 1px':>12} {'dz@zmax 1px':>12} {'dz@zmin sub':>12} {'dz@zmax sub':>12} {'near mm':>8}")
    lines = [head]
    for r in rows:
        warn = "  d_max > width/2" if r.d_max > width / 2 else ""
        lines.append(f"{r.baseline_m * 1000:11.1f} {r.d_min:7.1f} {r.d_max:7.1f} {r.ndisp:6d} "
                     f"{r.dz_near_1px * 1000:12.2f} {r.dz_far_1px * 1000:12.2f} {r.dz_near_sub * 1000:12.2f} "
                     f"{r.dz_far_sub * 1000:12.2f} {r.overlap_m * 1000:8.0f}{warn}")
    lines.append("(depth steps in mm; 'near' = closest depth both cameras can see)")
    return "\n".join(lines)


def plot_plan(path: str | os.PathLike, focal_px: float, rows: Sequence[PlanRow], z_range: tuple[float, float],
              subpixel: float) -> None:
    """Plot depth step vs depth per baseline (1 px solid, subpixel dashed), atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    z = np.linspace(z_range[0], z_range[1], 100)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for r in rows:
        line, = ax.plot(z, depth_step(z, focal_px, r.baseline_m) * 1000, label=f"T = {r.baseline_m * 1000:.0f} mm")
        ax.plot(z, depth_step(z, focal_px, r.baseline_m, subpixel) * 1000, "--", color=line.get_color())
    ax.set_xlabel("depth z (m)")
    ax.set_ylabel("depth step dz (mm)")
    ax.set_title(f"dz = z^2/(f T) dd, f = {focal_px:.0f} px; solid 1 px, dashed {subpixel:g} px")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=os.path.splitext(str(path))[1].lstrip(".") or "png", dpi=100)
    plt.close(fig)


def parse_range(text: str, steps: int = 5) -> list[float]:
    """``"a:b"`` -> ``steps`` values from a to b; ``"a:b:s"`` -> a, a+s, ... b; ``"a"`` -> [a]."""
    try:
        parts = [float(p) for p in str(text).split(":")]
    except ValueError as exc:
        raise ValueRangeError(f"expected a number or a range like 0.04:0.12, got {text!r}") from exc
    if len(parts) == 1:
        return parts
    if len(parts) == 2:
        a, b = parts
        if b < a:
            raise ValueRangeError(f"range {text!r} runs backwards")
        return [float(v) for v in np.linspace(a, b, max(int(steps), 2))] if b > a else [a]
    if len(parts) == 3:
        a, b, s = parts
        if s <= 0 or b < a:
            raise ValueRangeError(f"range {text!r} needs a <= b and a positive step")
        n = int(math.floor((b - a) / s + 1e-9)) + 1
        return [a + i * s for i in range(n)]
    raise ValueRangeError(f"expected a, a:b or a:b:step, got {text!r}")

