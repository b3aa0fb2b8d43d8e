"""The arm's reachable workspace: which tool points the joint limits allow.

Because the base only turns the arm about the vertical axis, the workspace is a solid of
revolution (cut to the base's angular range): everything is decided in the r-z plane,
``r`` the tool point's distance from the base axis and ``z`` its height (metres, base
frame). :func:`reach_at_height` gives the radial intervals (an annulus, or a few) at one
height; :func:`reachable_rz` checks a whole grid at once with the same geometry as
:func:`rapnet.arm.kinematics.ik`; :func:`reachable` checks 3D points through IK itself.
:func:`plot_workspace` draws the r-z region and the cell (tray, bins) seen from above.
"""

from __future__ import annotations

import math
import os
from typing import Optional, Sequence

import numpy as np

from rapnet.arm.kinematics import ArmModel, ik
from rapnet.errors import ShapeError, UnreachableError
from rapnet.io.atomic import atomic_path

__all__ = ["reach_at_height", "reachable_rz", "reachable", "plot_workspace"]

_TOL = 1e-9


def _valid(arm: ArmModel, rear: np.ndarray, fore: np.ndarray) -> np.ndarray:
    """Which (rear arm, forearm) pairs satisfy their ranges and the coupled limit."""
    j1, j2 = arm.joints[1], arm.joints[2]
    ok = (rear >= j1.lo - _TOL) & (rear <= j1.hi + _TOL) & (fore >= j2.lo - _TOL) & (fore <= j2.hi + _TOL)
    if arm.coupled is not None:
        c = fore - rear
        ok &= (c >= arm.coupled[0] - _TOL) & (c <= arm.coupled[1] + _TOL)
    return ok


def _branches(arm: ArmModel, rear: np.ndarray, z: float, tool: Optional[str]):
    """For each rear arm angle, both forearm angles that put the tool at height ``z``,
    with the radial distance each gives and whether it is within the limits."""
    t = arm.tool(tool)
    s = (arm.shoulder_height + arm.rear_arm * np.cos(rear) - (z + t.down)) / arm.forearm
    has = np.abs(s) <= 1.0
    a = np.arcsin(np.clip(s, -1.0, 1.0))
    out = []
    for fore in (a, math.pi - a):
        fore = np.where(fore > math.pi, fore - 2 * math.pi, fore)
        r = arm.rear_arm * np.sin(rear) + arm.forearm * np.cos(fore) + t.forward
        out.append((fore, r, has & _valid(arm, rear, fore)))
    return out


def _refine(arm: ArmModel, z: float, tool: Optional[str], branch: int, good: float, bad: float) -> float:
    """Bisect the rear arm angle between a valid and an invalid sample of one branch."""
    for _ in range(40):
        mid = 0.5 * (good + bad)
        if _branches(arm, np.array([mid]), z, tool)[branch][2][0]:
            good = mid
        else:
            bad = mid
    return good


def reach_at_height(arm: ArmModel, z: float, tool: Optional[str] = None,
                    samples: int = 721) -> list[tuple[float, float]]:
    """The radial intervals ``[(r_min, r_max), ...]`` (metres from the base axis) the tool
    point reaches at tool height ``z`` (metres), sorted and merged; ``[]`` if none.

    The rear arm's range is swept with ``samples`` angles (run ends bisected to 1e-12 rad),
    the forearm angle solved for the height on both branches and kept where every joint
    and the coupled limit allow it. Usually one interval: the annulus at that height.
    """
    j1 = arm.joints[1]
    rear = np.linspace(j1.lo, j1.hi, int(samples))
    intervals = []
    for k, (_, r, ok) in enumerate(_branches(arm, rear, float(z), tool)):
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            continue
        runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
        for run in runs:
            lo_i, hi_i = run[0], run[-1]
            ends = [rear[lo_i], rear[hi_i]]
            if lo_i > 0:
                ends[0] = _refine(arm, z, tool, k, rear[lo_i], rear[lo_i - 1])
            if hi_i < rear.size - 1:
                ends[1] = _refine(arm, z, tool, k, rear[hi_i], rear[hi_i + 1])
            rr = np.concatenate([r[run], _branches(arm, np.array(ends), z, tool)[k][1]])
            intervals.append((float(rr.min()), float(rr.max())))
    intervals.sort()
    merged: list[tuple[float, float]] = []
    for lo, hi in intervals:
        if merged and lo <= merged[-1][1] + 1e-9:
            merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
        else:
            merged.append((lo, hi))
    return merged


def reachable_rz(arm: ArmModel, r, z, tool: Optional[str] = None) -> np.ndarray:
    """Whether tool points at radius ``r`` and height ``z`` (metres, broadcast together)
    have an elbow branch within the rear arm, forearm and coupled limits.

    The same geometry as :func:`rapnet.arm.kinematics.ik`, vectorised; the base and wrist
    ranges are not part of the r-z plane (see :func:`reachable` for full 3D targets).
    """
    r, z = np.broadcast_arrays(np.asarray(r, np.float64), np.asarray(z, np.float64))
    t = arm.tool(tool)
    L1, L2 = arm.rear_arm, arm.forearm
    a = r - t.forward
    bz = z + t.down - arm.shoulder_height
    d = np.hypot(a, bz)
    inside = (d <= L1 + L2 + 1e-12) & (d >= abs(L1 - L2) - 1e-12)
    c = np.clip((d * d - L1 * L1 - L2 * L2) / (2 * L1 * L2), -1.0, 1.0)
    alpha = np.arctan2(bz, a)
    ok = np.zeros(r.shape, bool)
    for delta in (-np.arccos(c), np.arccos(c)):
        th1 = alpha - np.arctan2(L2 * np.sin(delta), L1 + L2 * np.cos(delta))
        rear = np.angle(np.exp(1j * (math.pi / 2 - th1)))
        fore = np.angle(np.exp(-1j * (th1 + delta)))
        ok |= _valid(arm, rear, fore)
    return inside & ok


def reachable(arm: ArmModel, points, yaw: float = 0.0, tool: Optional[str] = None,
              yaw_period: Optional[float] = None) -> np.ndarray:
    """bool (N,): which base-frame points (N, 3), metres, IK accepts with tool yaw ``yaw``."""
    p = np.asarray(points, np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ShapeError(f"points must be (N, 3), got {p.shape}")
    out = np.zeros(len(p), bool)
    for i, x in enumerate(p):
        try:
            ik(arm, x, yaw, tool=tool, yaw_period=yaw_period)
            out[i] = True
        except UnreachableError:
            pass
    return out


def _rect(ax, centre, size, **kw):
    from matplotlib.patches import Rectangle

    ax.add_patch(Rectangle((centre[0] - size[0] / 2, centre[1] - size[1] / 2), size[0], size[1], fill=False, **kw))


def plot_workspace(path: str | os.PathLike, arm: ArmModel, cell=None, tool: Optional[str] = None,
                   heights: Sequence[float] = (), resolution: float = 0.002) -> None:
    """Write a picture (PNG/PDF/SVG by suffix, atomically): left, the reachable region in
    the r-z plane (mm), with the given tool heights marked; right, the base-frame x-y plane
    from above with the reachable annulus at each height (cut to the base range) and, when
    ``cell`` is given, its tray and bins."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = arm.tool(tool)
    reach = arm.rear_arm + arm.forearm + t.forward
    rs = np.arange(0.0, reach + 0.02, resolution)
    zs = np.arange(-t.down - 0.1, arm.shoulder_height + arm.rear_arm + arm.forearm, resolution)
    mask = reachable_rz(arm, rs[None, :], zs[:, None], tool)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5.5))
    ax1.contourf(rs * 1000, zs * 1000, mask.astype(float), levels=[0.5, 1.5], colors=["#9ecae1"])
    ax1.contour(rs * 1000, zs * 1000, mask.astype(float), levels=[0.5], colors=["#3182bd"])
    ax1.axhline(0.0, color="k", lw=0.8)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    base = arm.joints[0]
    ang = np.linspace(base.lo, base.hi, 200)
    for k, h in enumerate(heights):
        col = colours[(k + 1) % len(colours)]
        ax1.axhline(h * 1000, color=col, ls="--", lw=1, label=f"z = {h * 1000:.0f} mm")
        for lo, hi in reach_at_height(arm, h, tool):
            ax1.plot([lo * 1000, hi * 1000], [h * 1000] * 2, color=col, lw=3)
            xs = np.concatenate([hi * np.cos(ang), lo * np.cos(ang[::-1]), [hi * np.cos(ang[0])]])
            ys = np.concatenate([hi * np.sin(ang), lo * np.sin(ang[::-1]), [hi * np.sin(ang[0])]])
            ax2.plot(xs * 1000, ys * 1000, color=col, lw=1.2, label=f"reach at z = {h * 1000:.0f} mm")
    ax1.set_xlabel("r: distance from the base axis (mm)")
    ax1.set_ylabel("z: tool height (mm)")
    ax1.set_title(f"{arm.name}: reachable tool points ({tool or arm.default_tool} tool)")
    ax1.set_aspect("equal")
    ax1.grid(True, alpha=0.3)
    if heights:
        ax1.legend(loc="lower left", fontsize=8)
    if cell is not None:
        _rect(ax2, cell.tray_centre[:2] * 1000, cell.tray_inner * 1000, color="k", lw=1.5)
        ax2.annotate("tray", cell.tray_centre[:2] * 1000, ha="center", va="center")
        for b in cell.bins:
            _rect(ax2, b.centre[:2] * 1000, b.inner * 1000, color="#d62728", lw=1.2)
            ax2.annotate(f"{b.name}\n{', '.join(b.classes)}", b.centre[:2] * 1000, ha="center", va="center", fontsize=7)
    ax2.plot([0], [0], "k+", ms=12)
    ax2.set_xlabel("x (mm, forward)")
    ax2.set_ylabel("y (mm, left)")
    ax2.set_title("from above: reach per height, tray and bins")
    ax2.set_aspect("equal")
    ax2.grid(True, alpha=0.3)
    if heights:
        ax2.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=os.path.splitext(str(path))[1].lstrip(".") or "png", dpi=100)
    plt.close(fig)
