"""The central data types of rapnet and the conventions they carry.

Conventions (written once, here; everything else converts at its edges):

* **Disparity** is float32 ``(H, W)`` in pixels of the *left rectified* image, positive,
  left referenced: a left pixel ``(x, y)`` matches the right pixel ``(x - d, y)``.
  Invalid pixels are ``NaN`` (never 0, never negative).
* **Cost volumes** are float32 ``(H, W, D)``, disparity last and contiguous, with
  ``d = d_min + index``. **Lower is better, always**; samples whose right pixel falls
  outside the image are ``+inf``.
* **Depth** is in metres, ``z = f * T / d``; NaN where the disparity is invalid or ``<= 0``.
* **Frames**: camera frame as OpenCV (x right, y down, z forward). Robot base frame x
  forward, y left, z up. A transform is a 4x4 matrix named ``T_<to>_<from>``.
* **Units**: metres and radians inside the library.
* **Images** at public boundaries: numpy ``(H, W)`` or ``(H, W, 3)``, uint8 or float32,
  channel order as OpenCV holds them (BGR) unless a function says otherwise.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from rapnet.errors import CalibrationError, ShapeError, ValueRangeError

__all__ = [
    "StereoCalibration",
    "StereoPair",
    "CostVolume",
    "Disparity",
    "check_image",
    "check_pair_images",
    "disparity_to_depth",
    "depth_to_disparity",
]


def check_image(img: np.ndarray, name: str = "image") -> np.ndarray:
    """Check that ``img`` is a usable image: (H, W) or (H, W, C), finite, non-empty.

    Returns the array unchanged. Raises :class:`ShapeError` or :class:`ValueRangeError`.
    """
    if not isinstance(img, np.ndarray):
        raise ShapeError(f"{name}: expected a numpy array, got {type(img).__name__}")
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (1, 3, 4)):
        raise ShapeError(f"{name}: expected shape (H, W) or (H, W, 1|3|4), got {img.shape}")
    if img.shape[0] == 0 or img.shape[1] == 0:
        raise ShapeError(f"{name}: image is empty, shape {img.shape}")
    if img.dtype.kind == "f" and not np.isfinite(img).all():
        n = int((~np.isfinite(img)).sum())
        raise ValueRangeError(f"{name}: {n} pixels are NaN or infinite; images must be finite")
    if img.dtype.kind not in "fui":
        raise ShapeError(f"{name}: expected uint8/uint16/float pixels, got dtype {img.dtype}")
    return img


def check_pair_images(left: np.ndarray, right: np.ndarray) -> None:
    """Check two views for use as a stereo pair: same height, width and channels."""
    check_image(left, "left image")
    check_image(right, "right image")
    if left.shape != right.shape:
        raise ShapeError(
            f"left and right images must have the same size and channels: "
            f"left {left.shape}, right {right.shape}"
        )


_DISTORTION_SIZES = (0, 4, 5, 8, 12, 14)  # the coefficient counts OpenCV's camera models take


def _mat(value, shape, name) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.size != int(np.prod(shape)):
        raise CalibrationError(f"{name}: expected {shape} values, got shape {arr.shape}")
    return arr.reshape(shape)


@dataclass
class StereoCalibration:
    """Calibration of a stereo rig.

    Attributes:
        K1, K2: 3x3 camera matrices (pixels).
        D1, D2: distortion coefficients (OpenCV order k1 k2 p1 p2 [k3 ...]).
        R: 3x3 rotation of the right camera relative to the left (x_right = R x_left + T).
        T: translation (3,), metres; for a rig with the right camera to the right,
            ``T[0] < 0`` (OpenCV convention).
        image_size: (width, height) in pixels.
        R1, R2, P1, P2, Q: rectification (OpenCV ``stereoRectify``), when computed.
    """

    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    image_size: tuple[int, int]
    R1: Optional[np.ndarray] = None
    R2: Optional[np.ndarray] = None
    P1: Optional[np.ndarray] = None
    P2: Optional[np.ndarray] = None
    Q: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        self.K1 = _mat(self.K1, (3, 3), "K1")
        self.K2 = _mat(self.K2, (3, 3), "K2")
        self.D1 = np.asarray(self.D1, dtype=np.float64).ravel()
        self.D2 = np.asarray(self.D2, dtype=np.float64).ravel()
        self.R = _mat(self.R, (3, 3), "R")
        self.T = _mat(self.T, (3,), "T")
        for name in ("R1", "R2"):
            if getattr(self, name) is not None:
                setattr(self, name, _mat(getattr(self, name), (3, 3), name))
        for name in ("P1", "P2"):
            if getattr(self, name) is not None:
                setattr(self, name, _mat(getattr(self, name), (3, 4), name))
        if self.Q is not None:
            self.Q = _mat(self.Q, (4, 4), "Q")
        w, h = (int(v) for v in self.image_size)
        if w <= 0 or h <= 0:
            raise CalibrationError(f"image_size must be positive (width, height), got {self.image_size}")
        self.image_size = (w, h)
        for name in ("K1", "K2", "D1", "D2", "R", "T", "R1", "R2", "P1", "P2", "Q"):
            value = getattr(self, name)
            if value is not None and not np.all(np.isfinite(value)):
                raise CalibrationError(f"{name} contains NaN or inf")
        for name in ("D1", "D2"):
            if getattr(self, name).size not in _DISTORTION_SIZES:
                raise CalibrationError(f"{name} has {getattr(self, name).size} distortion coefficients; OpenCV uses "
                                       f"{', '.join(map(str, _DISTORTION_SIZES[1:]))} (or none)")
        if self.K1[0, 0] <= 0 or self.K2[0, 0] <= 0:
            raise CalibrationError(
                f"focal lengths must be positive, got fx={self.K1[0, 0]} and {self.K2[0, 0]}"
            )
        if abs(np.linalg.det(self.R) - 1.0) > 1e-3:
            raise CalibrationError(f"R is not a rotation (det = {np.linalg.det(self.R):.4f})")
        if np.linalg.norm(self.T) <= 0:
            raise CalibrationError("baseline is zero: T must be the offset of the right camera")

    @classmethod
    def ideal(
        cls,
        width: int,
        height: int,
        hfov_deg: float,
        baseline_m: float,
    ) -> "StereoCalibration":
        """An ideal rectified rig: identical pinhole cameras, no distortion, parallel axes.

        Args:
            width, height: image size in pixels.
            hfov_deg: horizontal field of view in degrees.
            baseline_m: distance between the optical centres in metres (> 0).

        >>> c = StereoCalibration.ideal(640, 480, 70.0, 0.06)
        >>> round(c.focal_px, 1), round(c.baseline_m, 3), c.is_rectified
        (457.0, 0.06, True)
        """
        if not 1.0 < hfov_deg < 179.0:
            raise CalibrationError(f"hfov_deg must be in (1, 179), got {hfov_deg}")
        if baseline_m <= 0:
            raise CalibrationError(f"baseline_m must be positive, got {baseline_m}")
        f = (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
        cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
        K = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
        T = np.array([-baseline_m, 0.0, 0.0])
        P1 = np.hstack([K, np.zeros((3, 1))])
        P2 = P1.copy()
        P2[0, 3] = -f * baseline_m
        Q = np.array(
            [[1, 0, 0, -cx], [0, 1, 0, -cy], [0, 0, 0, f], [0, 0, 1.0 / baseline_m, 0]],
            dtype=np.float64,
        )
        return cls(K, np.zeros(5), K.copy(), np.zeros(5), np.eye(3), T, (width, height),
                   R1=np.eye(3), R2=np.eye(3), P1=P1, P2=P2, Q=Q)

    @property
    def is_rectified(self) -> bool:
        """True when the rectification (P1, P2) is known."""
        return self.P1 is not None and self.P2 is not None

    @property
    def focal_px(self) -> float:
        """Focal length of the rectified cameras in pixels (P1[0,0]); K1's if unrectified."""
        return float(self.P1[0, 0] if self.P1 is not None else self.K1[0, 0])

    @property
    def baseline_m(self) -> float:
        """Baseline in metres (positive)."""
        if self.P2 is not None and self.P2[0, 3] != 0:
            return float(abs(self.P2[0, 3] / self.P2[0, 0]))
        return float(np.linalg.norm(self.T))

    @property
    def principal_point(self) -> tuple[float, float]:
        """(cx, cy) of the rectified left camera."""
        P = self.P1 if self.P1 is not None else self.K1
        return float(P[0, 2]), float(P[1, 2])

    def disparity_range(self, z_min: float, z_max: float) -> tuple[float, float]:
        """Disparities (d_min, d_max) of depths [z_min, z_max] metres: d = T*f/z."""
        if not 0 < z_min < z_max:
            raise ValueRangeError(f"need 0 < z_min < z_max, got z_min={z_min}, z_max={z_max}")
        tf = self.baseline_m * self.focal_px
        return tf / z_max, tf / z_min

    def scaled(self, factor: float) -> "StereoCalibration":
        """The same rig seen at ``factor`` times the resolution (intrinsics scaled)."""
        if factor <= 0:
            raise ValueRangeError(f"scale factor must be positive, got {factor}")
        S = np.diag([factor, factor, 1.0])

        def sc(P):
            if P is None:
                return None
            out = S @ P
            return out

        Q = None
        if self.Q is not None:
            Q = self.Q.copy()
            Q[0, 3] *= factor
            Q[1, 3] *= factor
            Q[2, 3] *= factor
        w, h = self.image_size
        return dataclasses.replace(
            self, K1=S @ self.K1, K2=S @ self.K2, P1=sc(self.P1), P2=sc(self.P2), Q=Q,
            image_size=(int(round(w * factor)), int(round(h * factor))),
        )


@dataclass
class StereoPair:
    """Left and right images of one instant.

    Attributes:
        left, right: numpy images of the same shape (see module conventions).
        rectified: True when epipolar lines are image rows (matching may proceed).
        calibration: the rig, if known; for a rectified pair, its rectified calibration.
    """

    left: np.ndarray
    right: np.ndarray
    rectified: bool = True
    calibration: Optional[StereoCalibration] = None

    def __post_init__(self) -> None:
        check_pair_images(self.left, self.right)
        if self.calibration is not None:
            w, h = self.calibration.image_size
            if (self.left.shape[1], self.left.shape[0]) != (w, h):
                raise CalibrationError(
                    f"calibration is for {w}x{h} images, the pair is "
                    f"{self.left.shape[1]}x{self.left.shape[0]}; use a calibration of this "
                    f"resolution or StereoCalibration.scaled()"
                )

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.left.shape[0]), int(self.left.shape[1])


@dataclass
class CostVolume:
    """A matching cost volume.

    Attributes:
        cost: float32 (H, W, D), C-contiguous; ``cost[y, x, i]`` is the cost of disparity
            ``d_min + i`` at left pixel (x, y). Lower is better; +inf where x - d leaves
            the right image.
        d_min: disparity of index 0 (integer pixels).
    """

    cost: np.ndarray
    d_min: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.cost, np.ndarray) or self.cost.ndim != 3:
            shape = getattr(self.cost, "shape", None)
            raise ShapeError(f"cost volume must be a (H, W, D) array, got shape {shape}")
        if self.cost.shape[2] == 0:
            raise ShapeError("cost volume has no disparities (D = 0)")
        self.cost = np.ascontiguousarray(self.cost, dtype=np.float32)
        self.d_min = int(self.d_min)
        if self.cost.size and np.isnan(self.cost).any():
            raise ValueRangeError("cost volume contains NaN; use +inf for impossible samples")

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.cost.shape  # type: ignore[return-value]

    @property
    def ndisp(self) -> int:
        return int(self.cost.shape[2])

    @property
    def d_max(self) -> int:
        """One past the largest disparity: the range is [d_min, d_max)."""
        return self.d_min + self.ndisp

    def disparities(self) -> np.ndarray:
        """The disparity of each index, float32 (D,)."""
        return np.arange(self.d_min, self.d_max, dtype=np.float32)


@dataclass
class Disparity:
    """A left-referenced disparity map.

    Attributes:
        data: float32 (H, W), pixels, x_right = x_left - d; NaN = invalid.
        confidence: optional float32 (H, W) in [0, 1], higher = more trustworthy.
    """

    data: np.ndarray
    confidence: Optional[np.ndarray] = field(default=None)

    def __post_init__(self) -> None:
        if not isinstance(self.data, np.ndarray) or self.data.ndim != 2:
            raise ShapeError(
                f"disparity must be a (H, W) array, got shape {getattr(self.data, 'shape', None)}"
            )
        self.data = np.asarray(self.data, dtype=np.float32)
        if self.confidence is not None:
            self.confidence = np.asarray(self.confidence, dtype=np.float32)
            if self.confidence.shape != self.data.shape:
                raise ShapeError(
                    f"confidence shape {self.confidence.shape} differs from disparity {self.data.shape}"
                )

    @property
    def shape(self) -> tuple[int, int]:
        return self.data.shape  # type: ignore[return-value]

    @property
    def valid(self) -> np.ndarray:
        """Boolean mask of valid (finite, > 0 allowed to be 0) pixels."""
        return np.isfinite(self.data)

    @property
    def density(self) -> float:
        """Fraction of pixels with a valid disparity."""
        return float(self.valid.mean()) if self.data.size else 0.0

    def to_depth(self, focal_px: float, baseline_m: float) -> np.ndarray:
        """Depth in metres, z = f*T/d; NaN where d is invalid or <= 0.

        >>> Disparity(np.array([[2.0, 0.0, np.nan]], np.float32)).to_depth(100.0, 0.1)
        array([[ 5., nan, nan]], dtype=float32)
        """
        return disparity_to_depth(self.data, focal_px, baseline_m)


def disparity_to_depth(disp: np.ndarray, focal_px: float, baseline_m: float) -> np.ndarray:
    """Depth (metres) of a disparity array: z = f*T/d, NaN where d is invalid or <= 0."""
    if focal_px <= 0 or baseline_m <= 0:
        raise ValueRangeError(f"focal_px and baseline_m must be positive, got {focal_px}, {baseline_m}")
    d = np.asarray(disp, dtype=np.float32)
    out = np.full(d.shape, np.nan, dtype=np.float32)
    ok = np.isfinite(d) & (d > 0)
    out[ok] = np.float32(focal_px * baseline_m) / d[ok]
    return out


def depth_to_disparity(depth: np.ndarray, focal_px: float, baseline_m: float) -> np.ndarray:
    """Disparity (pixels) of a depth array: d = f*T/z, NaN where z is invalid or <= 0."""
    return disparity_to_depth(depth, focal_px, baseline_m)  # the same map: d = fT/z
