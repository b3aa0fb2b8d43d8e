"""Unrectified ("raw") pairs: lens distortion and a small misalignment, with the true
calibration, for testing the rectification front end.

The renderer's ideal rectified cameras are turned into raw cameras without rendering
again: the raw LEFT camera shares the ideal left camera's pose; the raw RIGHT camera
shares the ideal right camera's centre but is rotated by a small ``R_ir`` (rays in the
ideal right frame = ``R_ir`` @ rays in the raw right frame). A rotation about the optical
centre is a homography, so each raw image is an exact resampling of the ideal view:
undistort each raw pixel with its (K, D), rotate, project with the ideal K.

The raw focal length is scaled up (slightly narrower view) until every raw pixel falls
inside the ideal image, so raw images have no empty borders. The true calibration is
``K1, D1, K2, D2``, ``R = R_ir^T``, ``T = -R_ir^T (b, 0, 0)`` (x_right = R x_left + T).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rapnet.errors import ConfigError
from rapnet.render.rig import RenderRig
from rapnet.types import StereoCalibration

__all__ = ["RawConfig", "draw_raw_rig", "raw_maps", "make_raw_views"]


@dataclass(frozen=True)
class RawConfig:
    """Ranges of the raw cameras (drawn uniformly per sample and camera).

    Attributes:
        k1, k2: radial distortion ranges.
        tangential: |p1|, |p2| bound.
        focal_spread: relative focal difference of each camera.
        principal_px: principal-point offset bound (pixels, each axis).
        rotation_deg: misalignment bound of the right camera about each axis (degrees).
    """

    k1: tuple[float, float] = (-0.15, 0.05)
    k2: tuple[float, float] = (-0.03, 0.05)
    tangential: float = 0.002
    focal_spread: float = 0.02
    principal_px: float = 8.0
    rotation_deg: float = 1.0

    def __post_init__(self) -> None:
        for n in ("k1", "k2"):
            lo, hi = getattr(self, n)
            if not -1.0 <= lo <= hi <= 1.0:
                raise ConfigError(f"raw.{n}: expected -1 <= low <= high <= 1, got ({lo}, {hi})")
        for n, hi in (("tangential", 0.05), ("focal_spread", 0.2), ("principal_px", 100.0), ("rotation_deg", 10.0)):
            if not 0 <= getattr(self, n) <= hi:
                raise ConfigError(f"raw.{n}: expected 0..{hi}, got {getattr(self, n)}")


def _rotation(rng: np.random.Generator, max_deg: float) -> np.ndarray:
    rvec = np.radians(rng.uniform(-max_deg, max_deg, 3))
    R, _ = cv2.Rodrigues(rvec)
    return R


def _to_ideal(rig: RenderRig, pts: np.ndarray, K, D, R_ideal_raw) -> np.ndarray:
    """Ideal-image positions (N, 2) of raw pixels ``pts`` (N, 2)."""
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 1e-9)
    und = cv2.undistortPoints(pts.reshape(-1, 1, 2), K, D, None, None, None, crit).reshape(-1, 2)
    rays = np.concatenate([und, np.ones((und.shape[0], 1))], axis=1) @ R_ideal_raw.T
    Ki = rig.K
    return np.stack([Ki[0, 0] * rays[:, 0] / rays[:, 2] + Ki[0, 2], Ki[1, 1] * rays[:, 1] / rays[:, 2] + Ki[1, 2]], 1)


def raw_maps(rig: RenderRig, K: np.ndarray, D: np.ndarray, R_ideal_raw: np.ndarray,
             step: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """For each raw pixel, where it lies in the ideal image: (map_x, map_y) float32 (H, W).

    The map is exact on a grid every ``step`` pixels and bicubic in between (the field is
    smooth: the interpolation error is far below 0.01 px); ``step=1`` computes every pixel.
    """
    h, w = rig.height, rig.width
    nx, ny = -(-(w - 1) // step) + 1, -(-(h - 1) // step) + 1
    v, u = np.mgrid[0:ny, 0:nx].astype(np.float64) * step
    xy = _to_ideal(rig, np.stack([u.ravel(), v.ravel()], axis=1), K, D, R_ideal_raw)
    cx, cy = xy[:, 0].reshape(ny, nx), xy[:, 1].reshape(ny, nx)
    if step == 1:
        return cx.astype(np.float32), cy.astype(np.float32)
    from scipy.interpolate import RectBivariateSpline

    ys, xs = np.arange(ny) * float(step), np.arange(nx) * float(step)
    fy, fx = np.arange(h, dtype=np.float64), np.arange(w, dtype=np.float64)
    return (RectBivariateSpline(ys, xs, cx)(fy, fx).astype(np.float32),
            RectBivariateSpline(ys, xs, cy)(fy, fx).astype(np.float32))


def _border(rig: RenderRig) -> np.ndarray:
    w, h = rig.width, rig.height
    xs, ys = np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)
    return np.concatenate([np.stack([xs, np.zeros(w)], 1), np.stack([xs, np.full(w, h - 1.0)], 1),
                           np.stack([np.zeros(h), ys], 1), np.stack([np.full(h, w - 1.0), ys], 1)])


def _fit_focal(rig: RenderRig, K: np.ndarray, D: np.ndarray, R: np.ndarray, margin: float = 1.0) -> np.ndarray:
    """Scale K's focal lengths until every raw pixel maps inside the ideal image."""
    K = K.copy()
    border = _border(rig)  # radial-type distortion: the extremes lie on the image border
    for _ in range(8):
        xy = _to_ideal(rig, border, K, D, R)
        cx, cy = (rig.width - 1) / 2, (rig.height - 1) / 2
        over = max(np.abs(xy[:, 0] - cx).max() / (cx - margin), np.abs(xy[:, 1] - cy).max() / (cy - margin))
        if over <= 1.0:
            return K
        K[0, 0] *= over * 1.002
        K[1, 1] *= over * 1.002
    return K


def draw_raw_rig(rng: np.random.Generator, rig: RenderRig, cfg: RawConfig) -> tuple[StereoCalibration, dict]:
    """Draw the raw cameras; returns the true calibration and the choices (JSON-ready)."""
    cams, info = {}, {}
    R_ir = _rotation(rng, cfg.rotation_deg)
    for name, R in (("left", np.eye(3)), ("right", R_ir)):
        f = rig.focal_px * (1.0 + rng.uniform(-cfg.focal_spread, cfg.focal_spread))
        c = np.array([(rig.width - 1) / 2, (rig.height - 1) / 2]) + rng.uniform(-cfg.principal_px, cfg.principal_px, 2)
        K = np.array([[f, 0, c[0]], [0, f, c[1]], [0, 0, 1.0]])
        D = np.array([rng.uniform(*cfg.k1), rng.uniform(*cfg.k2), *rng.uniform(-cfg.tangential, cfg.tangential, 2), 0.0])
        K = _fit_focal(rig, K, D, R)
        cams[name] = (K, D)
        info[name] = {"K": K.round(6).tolist(), "D": D.round(8).tolist()}
    R = R_ir.T
    T = -R_ir.T @ np.array([rig.baseline_m, 0.0, 0.0])
    info["R_ideal_raw_right"] = R_ir.round(9).tolist()
    calib = StereoCalibration(cams["left"][0], cams["left"][1], cams["right"][0], cams["right"][1], R, T,
                              (rig.width, rig.height))
    return calib, info


def make_raw_views(rig: RenderRig, calib: StereoCalibration, left: np.ndarray, right: np.ndarray,
                   depth_left: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Raw left/right images (resampled like ``left``) and the raw left depth (nearest).

    Args:
        left, right: ideal views (H, W, 3).
        depth_left: ideal left depth (H, W) metres, +inf unknown.
    Returns:
        (raw_left, raw_right, raw_depth_left).
    """
    R_ir = calib.R.T
    lx, ly = raw_maps(rig, calib.K1, calib.D1, np.eye(3))
    rx, ry = raw_maps(rig, calib.K2, calib.D2, R_ir)
    raw_l = cv2.remap(left, lx, ly, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    raw_r = cv2.remap(right, rx, ry, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    depth = np.where(np.isfinite(depth_left), depth_left, 0).astype(np.float32)
    raw_d = cv2.remap(depth, lx, ly, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    raw_d[raw_d <= 0] = np.inf
    return raw_l, raw_r, raw_d
