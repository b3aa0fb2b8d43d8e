"""The simulated cell's ground truth, for scoring only: every loose object's class, colour,
size and pose in the robot base frame, and the region of the cell it lies in.

A pick loop must never read this (it sees the cameras, as on the real cell); tests and
benchmarks compare what perception and the arm did against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

__all__ = ["TrueObject", "region_of", "top_face_centre", "make_true_object"]


@dataclass(frozen=True)
class TrueObject:
    """One loose object of the simulated cell, as it is now.

    Attributes:
        id: instance id (as in the segmentation of :meth:`SimCell.truth_views`).
        cls: render class, e.g. ``'brick_2x4'`` or ``'distractor_sphere'``.
        colour: Lego colour name (``'random'`` for distractors).
        size: studs ``'2x4'`` (short x long) for a brick, None otherwise.
        label: the sorting class ``'colour/size'`` the cell's bins match (None for distractors).
        dims_m: (3,) full body size, metres (a brick's long side along its body x).
        T_base_obj: 4x4 pose of the body centre in the base frame (metres).
        position: (3,) body centre in the base frame, metres.
        yaw: angle of the body's long axis about base z, radians in (-pi, pi] (a brick
            looks the same at yaw + pi).
        top: (3,) centre of the body face that points most upwards, base frame: where a
            suction cup lands.
        upright: the brick lies on its bottom face (studs up, within 10 degrees).
        region: ``'tray'``, a bin's name, ``'held'`` (by the tool), ``'handover'`` (moved
            by the scripted path) or ``'elsewhere'``.
    """

    id: int
    cls: str
    colour: str
    size: Optional[str]
    label: Optional[str]
    dims_m: np.ndarray
    T_base_obj: np.ndarray
    position: np.ndarray
    yaw: float
    top: np.ndarray
    upright: bool
    region: str


def top_face_centre(T_base_obj: np.ndarray, dims_m) -> np.ndarray:
    """Centre (3,) of the box face whose outward normal points most upwards."""
    R, p = T_base_obj[:3, :3], T_base_obj[:3, 3]
    k = int(np.argmax(np.abs(R[2])))
    s = 1.0 if R[2, k] > 0 else -1.0
    return p + s * R[:, k] * (float(dims_m[k]) / 2)


def region_of(cell, p_base: np.ndarray) -> str:
    """``'tray'``, a bin's name, or ``'elsewhere'`` for a point in the base frame (by its
    footprint inside the tray's or a bin's inner walls)."""
    d = np.asarray(p_base, np.float64)[:2] - cell.tray_centre[:2]
    if abs(d[0]) <= cell.tray_inner[0] / 2 and abs(d[1]) <= cell.tray_inner[1] / 2:
        return "tray"
    for b in cell.bins:
        d = np.asarray(p_base, np.float64)[:2] - b.centre[:2]
        if abs(d[0]) <= b.inner[0] / 2 and abs(d[1]) <= b.inner[1] / 2:
            return b.name
    return "elsewhere"


def make_true_object(cell, inst, T_base_obj: np.ndarray, held: bool, scripted: bool) -> TrueObject:
    """A :class:`TrueObject` of a SceneBuilder instance at ``T_base_obj``."""
    dims = np.asarray(inst.size_m, np.float64)
    size = label = None
    if inst.cls.startswith("brick_"):
        size = inst.cls[len("brick_"):]
        label = f"{inst.colour}/{size}"
    R = T_base_obj[:3, :3]
    yaw = math.atan2(R[1, 0], R[0, 0])
    region = "held" if held else "handover" if scripted else region_of(cell, T_base_obj[:3, 3])
    return TrueObject(id=int(inst.id), cls=inst.cls, colour=inst.colour, size=size, label=label, dims_m=dims,
                      T_base_obj=T_base_obj.copy(), position=T_base_obj[:3, 3].copy(), yaw=float(yaw),
                      top=top_face_centre(T_base_obj, dims), upright=bool(R[2, 2] > math.cos(math.radians(10))),
                      region=region)
