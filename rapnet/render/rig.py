"""The rendered rig: a rectified pinhole stereo pair taken from a StereoCalibration.

MuJoCo cameras are ideal pinholes with square pixels, the principal point at the image
centre and a vertical field of view ``fovy``. A rig file is accepted for rendering when it
describes such a pair: K1 == K2, fx == fy, (cx, cy) = ((w-1)/2, (h-1)/2) in OpenCV pixel
coordinates (pixel centres at integers, as StereoCalibration.ideal writes them), no
distortion, R = I and T = (-b, 0, 0). Anything else is named in a CalibrationError.

Poses: ``T_world_cam`` is the 4x4 pose of the LEFT camera in the OpenCV convention
(x right, y down, z forward); the right camera sits at ``+b`` along the left camera's x.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rapnet.errors import CalibrationError
from rapnet.types import StereoCalibration

__all__ = ["RenderRig", "load_rig", "look_at", "cv_to_mujoco_quat", "project", "default_rig_path"]

_TOL_PX = 1e-3


def default_rig_path(size: tuple[int, int] = (640, 480)) -> Path:
    """Path of the bundled course rig (AR0330, 70 deg HFOV, 6 cm) at ``size``."""
    p = Path(__file__).resolve().parent.parent / "configs" / "rigs" / f"ar0330_{size[0]}x{size[1]}.yaml"
    if not p.is_file():
        raise CalibrationError(f"no bundled rig for {size[0]}x{size[1]}: {p} does not exist")
    return p


@dataclass(frozen=True)
class RenderRig:
    """An ideal rectified stereo rig as MuJoCo renders it.

    Attributes:
        width, height: image size in pixels.
        focal_px: focal length fx = fy in pixels.
        baseline_m: distance between the optical centres in metres.
    """

    width: int
    height: int
    focal_px: float
    baseline_m: float

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise CalibrationError(f"image size must be at least 8x8, got {self.width}x{self.height}")
        if not (self.focal_px > 0 and math.isfinite(self.focal_px)):
            raise CalibrationError(f"focal_px must be positive, got {self.focal_px}")
        if not (0 < self.baseline_m < 10):
            raise CalibrationError(f"baseline_m must be in (0, 10) m, got {self.baseline_m}")

    @classmethod
    def from_calibration(cls, calib: StereoCalibration, source: str = "calibration") -> "RenderRig":
        """Check that ``calib`` is an ideal rectified rig and take its size, focal, baseline."""
        w, h = calib.image_size
        for name in ("K1", "K2"):
            K = getattr(calib, name)
            fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
            if abs(fx - fy) > 1e-6 * fx:
                raise CalibrationError(f"{source}: {name} has fx={fx} != fy={fy}; MuJoCo renders square pixels")
            if abs(cx - (w - 1) / 2) > _TOL_PX or abs(cy - (h - 1) / 2) > _TOL_PX:
                raise CalibrationError(
                    f"{source}: {name} principal point ({cx}, {cy}) is not the image centre "
                    f"(({w - 1}/2, {h - 1}/2) = ({(w - 1) / 2}, {(h - 1) / 2})) of a {w}x{h} image"
                )
            if abs(K[0, 1]) > 1e-9 or np.abs(K[2] - [0, 0, 1]).max() > 1e-9:
                raise CalibrationError(f"{source}: {name} must be [[f,0,cx],[0,f,cy],[0,0,1]], got {K.tolist()}")
        if np.abs(calib.K1 - calib.K2).max() > 1e-6:
            raise CalibrationError(f"{source}: K1 and K2 differ; the renderer needs identical cameras")
        for name in ("D1", "D2"):
            if np.abs(getattr(calib, name)).max(initial=0) > 0:
                raise CalibrationError(f"{source}: {name} is not zero; give the rectified (undistorted) rig")
        if np.abs(calib.R - np.eye(3)).max() > 1e-9:
            raise CalibrationError(f"{source}: R is not the identity; give the rectified rig")
        T = calib.T
        if not (T[0] < 0 and abs(T[1]) < 1e-9 and abs(T[2]) < 1e-9):
            raise CalibrationError(
                f"{source}: T must be (-baseline, 0, 0) (right camera to the right), got {T.tolist()}"
            )
        if calib.P1 is not None and abs(calib.P1[0, 0] - calib.K1[0, 0]) > 1e-6 * calib.K1[0, 0]:
            raise CalibrationError(f"{source}: P1 focal {calib.P1[0, 0]} differs from K1's {calib.K1[0, 0]}")
        return cls(int(w), int(h), float(calib.K1[0, 0]), float(-T[0]))

    @property
    def fovy_deg(self) -> float:
        """Vertical field of view in degrees (what MuJoCo's camera takes)."""
        return math.degrees(2.0 * math.atan((self.height / 2.0) / self.focal_px))

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2.0 * math.atan((self.width / 2.0) / self.focal_px))

    @property
    def K(self) -> np.ndarray:
        """3x3 camera matrix (pixels), principal point ((w-1)/2, (h-1)/2)."""
        return np.array([[self.focal_px, 0, (self.width - 1) / 2],
                         [0, self.focal_px, (self.height - 1) / 2], [0, 0, 1.0]])

    def calibration(self) -> StereoCalibration:
        """The rig as a StereoCalibration (rectified, ideal)."""
        return StereoCalibration.ideal(self.width, self.height, self.hfov_deg, self.baseline_m)

    def disparity(self, z_m: float) -> float:
        """Disparity in pixels of depth ``z_m``: d = f*b/z."""
        return self.focal_px * self.baseline_m / z_m

    def depth(self, d_px: float) -> float:
        return self.focal_px * self.baseline_m / d_px

    def summary(self) -> dict:
        """A JSON-ready description (written into every sample's meta.json)."""
        return {"width": self.width, "height": self.height, "focal_px": round(self.focal_px, 6),
                "baseline_m": round(self.baseline_m, 9), "cx": (self.width - 1) / 2,
                "cy": (self.height - 1) / 2, "hfov_deg": round(self.hfov_deg, 6),
                "fovy_deg": round(self.fovy_deg, 6)}

    def resized(self, width: int, height: int) -> "RenderRig":
        """The same rig at another resolution: focal scaled by the width ratio.

        Raises:
            CalibrationError: the aspect ratio changes (the pixels would not stay square).
        """
        if abs(width * self.height - height * self.width) > max(self.width, self.height) * 0.01:
            raise CalibrationError(
                f"--size {width}x{height} changes the aspect ratio of the {self.width}x{self.height} rig"
            )
        return RenderRig(width, height, self.focal_px * width / self.width, self.baseline_m)


def load_rig(path: str | os.PathLike) -> RenderRig:
    """Read a rig file (OpenCV YAML, rapnet.io.load_calibration) and check it renders.

    Raises:
        CalibrationError: missing or inconsistent fields, or a rig MuJoCo cannot render.
    """
    from rapnet.io import load_calibration

    return RenderRig.from_calibration(load_calibration(path), source=str(path))


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """4x4 ``T_world_cam`` of an OpenCV camera at ``eye`` looking at ``target``.

    ``up`` is the world direction that appears upwards in the image (it must not be
    parallel to the viewing direction).
    """
    eye, target, up = (np.asarray(v, np.float64) for v in (eye, target, up))
    z = target - eye
    if np.linalg.norm(z) < 1e-9:
        raise CalibrationError("look_at: eye and target coincide")
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:
        raise CalibrationError("look_at: up is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = eye
    return T


def cv_to_mujoco_quat(R_world_cv: np.ndarray) -> np.ndarray:
    """MuJoCo camera quaternion (w, x, y, z) of an OpenCV camera orientation.

    MuJoCo cameras look along their -z with y up: R_mj = R_cv @ diag(1, -1, -1).
    """
    R = np.asarray(R_world_cv, np.float64) @ np.diag([1.0, -1.0, -1.0])
    return rotation_to_quat(R)


def rotation_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a 3x3 rotation matrix, w >= 0."""
    m = np.asarray(R, np.float64)
    tr = np.trace(m)
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def project(rig: RenderRig, T_world_cam: np.ndarray, points_world: np.ndarray, right: bool = False) -> np.ndarray:
    """Pixel coordinates (N, 2) and depth (N,) of world points in the left (or right) view.

    Returns:
        (N, 3) array of (u, v, z): pixels (OpenCV, centres at integers) and depth in metres.
    """
    P = np.asarray(points_world, np.float64).reshape(-1, 3)
    T_cam_world = np.linalg.inv(T_world_cam)
    Xc = P @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    if right:
        Xc = Xc - np.array([rig.baseline_m, 0.0, 0.0])
    z = Xc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = rig.focal_px * Xc[:, 0] / z + (rig.width - 1) / 2
        v = rig.focal_px * Xc[:, 1] / z + (rig.height - 1) / 2
    return np.stack([u, v, z], axis=1)
