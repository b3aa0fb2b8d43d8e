"""Stereo rectification: maps computed once with OpenCV, applied with cv2 or kornia.

``cv2.stereoRectify`` gives R1 R2 P1 P2 Q; ``cv2.initUndistortRectifyMap`` gives, for each
rectified pixel, where to sample the raw image (float32 maps). The same maps drive
two paths:

* :class:`CvRectifier`: ``cv2.remap`` on numpy frames (H, W) / (H, W, 3).
* :class:`KorniaRectifier`: ``kornia.geometry.transform.remap`` on (B, C, H, W) float
  tensors. The sampling grid is normalised once in float64 (``align_corners=True``, the
  convention that matches ``cv2.remap``) and reused for every frame.

Both return the rectified calibration (:func:`rectified_calibration`): K1 = K2 = the
rectified intrinsics, no distortion, R = I, T = (-baseline, 0, 0), with P1 P2 Q set.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from rapnet.calib.photometric import PhotometricCorrection
from rapnet.errors import CalibrationError, ShapeError
from rapnet.types import StereoCalibration, StereoPair, check_pair_images

__all__ = ["stereo_rectify", "rectified_calibration", "rectify_points", "epipolar_rms",
           "RectificationMaps", "CvRectifier", "KorniaRectifier", "check_image_size"]


def stereo_rectify(calib: StereoCalibration, alpha: float = 0.0) -> StereoCalibration:
    """Fill R1 R2 P1 P2 Q of an unrectified calibration (``cv2.stereoRectify``).

    Args:
        calib: K1 D1 K2 D2 R T image_size.
        alpha: 0 keeps only valid pixels (zooms in), 1 keeps all source pixels, -1 is
            OpenCV's default.

    Raises:
        CalibrationError: the right camera is not to the right of the left one (cameras
            swapped), or the rig is vertical.
    """
    if calib.T[0] >= 0:
        raise CalibrationError(
            f"T = {np.round(calib.T, 4).tolist()} puts the 'right' camera to the left of the "
            f"'left' one (T[0] must be < 0): swap the left and right cameras/views")
    if abs(calib.T[1]) > abs(calib.T[0]):
        raise CalibrationError(
            f"T = {np.round(calib.T, 4).tolist()} is mostly vertical; rapnet matches along rows, "
            f"mount the cameras side by side")
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
        calib.K1, calib.D1, calib.K2, calib.D2, tuple(calib.image_size), calib.R,
        calib.T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY, alpha=alpha)
    return StereoCalibration(calib.K1, calib.D1, calib.K2, calib.D2, calib.R, calib.T,
                             calib.image_size, R1=R1, R2=R2, P1=P1, P2=P2, Q=Q)


def rectified_calibration(calib: StereoCalibration) -> StereoCalibration:
    """The calibration of the rectified pair: two identical distortion-free pinholes.

    K1 = K2 = P1[:, :3] (the right camera's principal point from P2), D = 0, R = I,
    T = (-baseline, 0, 0); R1 = R2 = I and P1 P2 Q kept, so ``focal_px``,
    ``baseline_m`` and ``is_rectified`` describe the rectified images.
    """
    if not calib.is_rectified or calib.Q is None:
        raise CalibrationError("calibration has no rectification (P1, P2, Q); run stereo_rectify first")
    K1 = calib.P1[:, :3].copy()
    K2 = calib.P2[:, :3].copy()
    B = calib.baseline_m
    return StereoCalibration(K1, np.zeros(5), K2, np.zeros(5), np.eye(3), np.array([-B, 0.0, 0.0]),
                             calib.image_size, R1=np.eye(3), R2=np.eye(3), P1=calib.P1.copy(),
                             P2=calib.P2.copy(), Q=calib.Q.copy())


def rectify_points(calib: StereoCalibration, pts: np.ndarray, camera: int) -> np.ndarray:
    """Raw pixel coordinates (N, 2) of camera 1 (left) or 2 (right) -> rectified pixels."""
    if not calib.is_rectified:
        raise CalibrationError("calibration has no rectification; run stereo_rectify first")
    K, D, R, P = ((calib.K1, calib.D1, calib.R1, calib.P1) if camera == 1
                  else (calib.K2, calib.D2, calib.R2, calib.P2))
    out = cv2.undistortPoints(np.asarray(pts, np.float64).reshape(-1, 1, 2), K, D, R=R, P=P,
                              criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10))
    return out.reshape(-1, 2)


def epipolar_rms(calib: StereoCalibration, corners_left, corners_right) -> tuple[float, np.ndarray]:
    """RMS of the row differences of corresponding corners after rectification.

    Returns:
        (rms_px over all corners, per-view RMS (N,)).
    """
    per_view = []
    all_dy = []
    for a, b in zip(corners_left, corners_right):
        dy = rectify_points(calib, a, 1)[:, 1] - rectify_points(calib, b, 2)[:, 1]
        per_view.append(float(np.sqrt(np.mean(dy ** 2))))
        all_dy.append(dy)
    dy = np.concatenate(all_dy) if all_dy else np.zeros(0)
    return float(np.sqrt(np.mean(dy ** 2))) if dy.size else float("nan"), np.asarray(per_view)


def check_image_size(calib: StereoCalibration, shape: tuple[int, ...], what: str = "images") -> None:
    """Raise CalibrationError when ``shape`` (H, W, ...) is not the calibration's size."""
    w, h = calib.image_size
    if (int(shape[1]), int(shape[0])) != (w, h):
        raise CalibrationError(
            f"calibration is for {w}x{h} images, the {what} are {shape[1]}x{shape[0]}; calibrate "
            f"at this resolution, set the cameras to {w}x{h}, or use StereoCalibration.scaled()")


@dataclass
class RectificationMaps:
    """Float32 (H, W) sampling maps of both cameras, and the calibrations they belong to.

    Attributes:
        map1x, map1y, map2x, map2y: raw-image coordinates sampled by each rectified pixel.
        calib: the unrectified calibration with R1 R2 P1 P2 Q.
        rectified: :func:`rectified_calibration` of ``calib``.
    """

    map1x: np.ndarray
    map1y: np.ndarray
    map2x: np.ndarray
    map2y: np.ndarray
    calib: StereoCalibration
    rectified: StereoCalibration

    @classmethod
    def from_calibration(cls, calib: StereoCalibration, alpha: float = 0.0) -> "RectificationMaps":
        """Maps of a calibration; rectifies it first (``alpha``) if R1..Q are missing."""
        if not calib.is_rectified or calib.R1 is None or calib.R2 is None:
            calib = stereo_rectify(calib, alpha)
        size = tuple(calib.image_size)
        m1x, m1y = cv2.initUndistortRectifyMap(calib.K1, calib.D1, calib.R1, calib.P1, size, cv2.CV_32FC1)
        m2x, m2y = cv2.initUndistortRectifyMap(calib.K2, calib.D2, calib.R2, calib.P2, size, cv2.CV_32FC1)
        return cls(m1x, m1y, m2x, m2y, calib, rectified_calibration(calib))

    @classmethod
    def from_file(cls, path, image_size: Optional[tuple[int, int]] = None, alpha: float = 0.0) -> "RectificationMaps":
        """Maps of a rig file (OpenCV YAML), checked against the frames' (width, height)."""
        from rapnet.io.calibration import load_calibration

        calib = load_calibration(path)
        if image_size is not None and tuple(image_size) != tuple(calib.image_size):
            w, h = calib.image_size
            raise CalibrationError(
                f"{path} is a calibration for {w}x{h} images, the frames are {image_size[0]}x{image_size[1]}; "
                f"calibrate at this resolution, set the cameras to {w}x{h}, or use StereoCalibration.scaled()")
        return cls.from_calibration(calib, alpha)

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.map1x.shape[0]), int(self.map1x.shape[1])


class CvRectifier:
    """Rectify numpy frames with ``cv2.remap`` (bilinear, zero outside the raw image).

    Args:
        maps: the float32 maps.
        photometric: optional correction applied to the rectified right image.
        interpolation: a cv2 interpolation flag.
        fixed_point: for uint8 frames, use maps converted once to OpenCV's fixed-point
            form (``cv2.convertMaps``, 1/32 px steps): faster (docs/performance.md), but no longer
            equal to the float path (a few grey levels on sharp edges).
    """

    def __init__(self, maps: RectificationMaps, photometric: Optional[PhotometricCorrection] = None,
                 interpolation: int = cv2.INTER_LINEAR, fixed_point: bool = False) -> None:
        self.maps = maps
        self.photometric = photometric
        self.interpolation = interpolation
        self._fixed = None
        if fixed_point:
            self._fixed = (cv2.convertMaps(maps.map1x, maps.map1y, cv2.CV_16SC2),
                           cv2.convertMaps(maps.map2x, maps.map2y, cv2.CV_16SC2))

    def rectify_images(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rectified (left, right), same dtype and channels as the input."""
        check_pair_images(left, right)
        check_image_size(self.maps.calib, left.shape)
        m = self.maps
        kw = dict(interpolation=self.interpolation, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        if self._fixed is not None and left.dtype == np.uint8:
            (a1, a2), (b1, b2) = self._fixed
        else:
            (a1, a2), (b1, b2) = (m.map1x, m.map1y), (m.map2x, m.map2y)
        lr = cv2.remap(left, a1, a2, **kw)
        rr = cv2.remap(right, b1, b2, **kw)
        if self.photometric is not None:
            rr = self.photometric.apply(rr)
        return lr, rr

    def __call__(self, left: np.ndarray, right: np.ndarray) -> StereoPair:
        """A rectified :class:`StereoPair` carrying the rectified calibration."""
        lr, rr = self.rectify_images(left, right)
        return StereoPair(lr, rr, rectified=True, calibration=self.maps.rectified)


class KorniaRectifier:
    """Rectify (B, C, H, W) float tensors with kornia's remap.

    By default the sampling runs in float64, where the result matches ``cv2.remap`` on
    float32 frames to ~2e-5 grey levels (0..255 images). ``dtype=torch.float32`` is
    faster (docs/performance.md), but its normalised sampling coordinates carry ~1e-5 px of
    rounding, which on the sharpest edges of a 0..255 image shows as up to ~6e-3 grey
    levels (mean ~1e-5): harmless for matching, not equal to the cv2 path within 1e-3.

    Args:
        maps: maps from :meth:`RectificationMaps.from_calibration`.
        device, dtype: where and in which precision the grids live and the sampling runs
            (default float64); :meth:`__call__` returns tensors of this dtype.
        photometric: optional correction applied to the rectified right images.
    """

    def __init__(self, maps: RectificationMaps, device="cpu", dtype=None,
                 photometric: Optional[PhotometricCorrection] = None) -> None:
        import torch

        self.maps = maps
        self.photometric = photometric
        self.dtype = dtype or torch.float64
        self.device = torch.device(device)
        h, w = maps.shape

        def grid(mx, my):
            gx = torch.from_numpy(mx.astype(np.float64) * (2.0 / (w - 1)) - 1.0)
            gy = torch.from_numpy(my.astype(np.float64) * (2.0 / (h - 1)) - 1.0)
            return gx[None].to(self.device, self.dtype), gy[None].to(self.device, self.dtype)

        self._g1 = grid(maps.map1x, maps.map1y)
        self._g2 = grid(maps.map2x, maps.map2y)

    def _check(self, t, name: str) -> None:
        if t.ndim != 4:
            raise ShapeError(f"{name}: expected a (B, C, H, W) tensor, got shape {tuple(t.shape)}")
        check_image_size(self.maps.calib, tuple(t.shape[2:]), name)

    def __call__(self, left, right):
        """Rectified (left, right) tensors, (B, C, H, W), in the rectifier's dtype."""
        from kornia.geometry.transform import remap

        self._check(left, "left tensor")
        self._check(right, "right tensor")
        if left.shape != right.shape:
            raise ShapeError(f"left and right tensors differ: {tuple(left.shape)} vs {tuple(right.shape)}")
        left = left.to(self.device, self.dtype)
        right = right.to(self.device, self.dtype)
        kw = dict(mode="bilinear", padding_mode="zeros", align_corners=True, normalized_coordinates=True)
        lr = remap(left, *self._g1, **kw)
        rr = remap(right, *self._g2, **kw)
        if self.photometric is not None:
            rr = self.photometric.apply_torch(rr)
        return lr, rr

    def rectify_pair(self, left: np.ndarray, right: np.ndarray) -> StereoPair:
        """Numpy frames in, a rectified float32 :class:`StereoPair` out (via tensors)."""
        import torch

        check_pair_images(left, right)

        def to_t(a):
            a = a.astype(np.float32)
            a = a[:, :, None] if a.ndim == 2 else a
            return torch.from_numpy(np.ascontiguousarray(a.transpose(2, 0, 1)))[None]

        lr, rr = self(to_t(left), to_t(right))

        def to_np(t, ndim):
            a = t[0].to("cpu", torch.float32).numpy().transpose(1, 2, 0)
            return np.ascontiguousarray(a[:, :, 0] if ndim == 2 else a)

        return StereoPair(to_np(lr, left.ndim), to_np(rr, right.ndim), rectified=True,
                          calibration=self.maps.rectified)
