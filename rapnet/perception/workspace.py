"""A known workspace: the tray floor plane and the tray's inner rectangle, given by the cell.

A robot cell knows where its tray is (``rapnet.arm.cell.Cell``: the tray centre and inner
size in the base frame, and the floor's thickness) and, from the hand-eye calibration,
where its cameras are. With both, the floor plane and the tray region in the image need
not be estimated from a noisy disparity: :func:`known_floor` builds the
:class:`~rapnet.perception.geometry.Floor` of a frame from them, so heights above the
floor are exact and the region is exactly the tray's floor (inset by a margin, clear of
the walls' inner faces).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rapnet.errors import ShapeError, ValueRangeError
from rapnet.perception.geometry import Floor, Rig, points_from_disparity, plane_height

__all__ = ["Workspace", "known_floor"]


@dataclass(frozen=True)
class Workspace:
    """The tray in the robot base frame (metres), its long sides along the base axes.

    Attributes:
        centre: (3,) the tray's centre on the surface it stands on (``Cell.tray_centre``).
        inner: (2,) inner size along base x and y.
        floor_thickness: the floor's top above ``centre[2]`` (the bundled trays: 6 mm).
        wall_height: the walls' height above the floor: the region is the part of the
            floor rectangle that lies inside the wall tops' rectangle in the image too.
        margin: the region stays this far inside the walls.
    """

    centre: np.ndarray
    inner: np.ndarray
    floor_thickness: float = 0.006
    wall_height: float = 0.018
    margin: float = 0.002

    def __post_init__(self) -> None:
        c, s = np.asarray(self.centre, np.float64), np.asarray(self.inner, np.float64)
        if c.shape != (3,) or s.shape != (2,) or not (np.all(np.isfinite(c)) and np.all(np.isfinite(s))):
            raise ShapeError(f"workspace centre must be 3 finite numbers and inner 2, got {self.centre!r}, "
                             f"{self.inner!r}")
        if np.any(s <= 2 * self.margin) or self.floor_thickness < 0 or self.wall_height < 0:
            raise ValueRangeError(f"workspace inner size {s.tolist()} m must exceed twice the margin "
                                  f"{self.margin} m; floor thickness and wall height must be >= 0")
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "inner", s)

    @classmethod
    def from_cell(cls, cell, floor_thickness: float = 0.006, wall_height: float = 0.018) -> "Workspace":
        """The workspace of a :class:`rapnet.arm.cell.Cell`'s tray."""
        return cls(cell.tray_centre, cell.tray_inner, floor_thickness, wall_height)

    @property
    def floor_z(self) -> float:
        """The floor's height in the base frame (metres)."""
        return float(self.centre[2] + self.floor_thickness)

    def corners_base(self, z: float, inset: float = 0.0) -> np.ndarray:
        """(4, 3) corners of the inner rectangle at base height ``z``, ``inset`` inside it."""
        hx, hy = self.inner / 2 - inset
        x, y = self.centre[:2]
        return np.array([[x - hx, y - hy, z], [x + hx, y - hy, z], [x + hx, y + hy, z], [x - hx, y + hy, z]])

    def floor_plane_cam(self, T_base_cam: np.ndarray) -> tuple[np.ndarray, float]:
        """(n, c) of the floor in the camera frame, ``n`` towards the camera (``n . p + c`` = height)."""
        T = np.asarray(T_base_cam, np.float64)
        if T.shape != (4, 4):
            raise ShapeError(f"T_base_cam must be 4x4, got {T.shape}")
        R, t = T[:3, :3], T[:3, 3]
        n = R.T @ np.array([0.0, 0.0, 1.0])
        p0 = R.T @ (np.array([0.0, 0.0, self.floor_z]) - t)
        c = -float(n @ p0)
        if c < 0:  # the camera below the floor: keep heights positive towards the camera anyway
            n, c = -n, -c
        return n, c

    def _polygons(self, T_base_cam: np.ndarray, rig: Rig) -> list[np.ndarray]:
        """Image polygons (4, 2) of the floor rectangle and the wall tops' rectangle, inset by ``margin``."""
        T = np.asarray(T_base_cam, np.float64)
        R, t = T[:3, :3], T[:3, 3]
        polys = []
        for z in (self.floor_z, self.floor_z + self.wall_height):
            p_cam = (self.corners_base(z, self.margin) - t) @ R
            if np.any(p_cam[:, 2] <= 0):
                raise ValueRangeError("the tray is (partly) behind the camera: check T_base_cam and the cell's tray")
            polys.append(np.round(rig.project(p_cam)).astype(np.int32))
        return polys

    def region(self, T_base_cam: np.ndarray, rig: Rig, shape: tuple[int, int]) -> np.ndarray:
        """bool (H, W): pixels that see the tray floor inside the walls (the floor rectangle and the
        wall tops' rectangle, both inset by ``margin``, intersected in the image)."""
        out = np.ones(shape, bool)
        for poly in self._polygons(T_base_cam, rig):
            img = np.zeros(shape, np.uint8)
            cv2.fillConvexPoly(img, poly, 1)
            out &= img.astype(bool)
        return out

    def inside(self, T_base_cam: np.ndarray, rig: Rig, shape: tuple[int, int]) -> np.ndarray:
        """bool (H, W): pixels that see into the tray up to its walls' tops: the floor and the walls'
        inner faces (the convex hull of both rectangles in the image). A brick standing against a
        wall shows its sides and top in front of the wall's inner face, outside :meth:`region`."""
        img = np.zeros(shape, np.uint8)
        cv2.fillConvexPoly(img, cv2.convexHull(np.concatenate(self._polygons(T_base_cam, rig))), 1)
        return img.astype(bool)


def known_floor(workspace: Workspace, T_base_cam: np.ndarray, rig: Rig, disp: np.ndarray) -> Floor:
    """The :class:`Floor` of a frame from the known tray: exact plane, tray region (and the view into
    the tray up to the walls' tops), heights of ``disp``.

    Args:
        workspace: the tray.
        T_base_cam: 4x4 camera -> base transform of this frame.
        rig: the rectified rig.
        disp: float32 (H, W) disparity of the left view (NaN invalid), for the height map.
    """
    plane = workspace.floor_plane_cam(T_base_cam)
    region = workspace.region(T_base_cam, rig, disp.shape)
    height = plane_height(points_from_disparity(disp, rig), plane).astype(np.float32)
    return Floor(plane, region, height, tray_found=bool(region.any()), known=True,
                 inside=workspace.inside(T_base_cam, rig, disp.shape))
