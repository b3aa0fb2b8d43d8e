"""ROS ``camera_info`` YAML files, one per camera (the camera_calibration_parsers layout).

Each file holds ``image_width``, ``image_height``, ``camera_name``, ``camera_matrix`` (K),
``distortion_model`` + ``distortion_coefficients`` (D), ``rectification_matrix`` (R1 or
R2) and ``projection_matrix`` (P1 or P2); matrices as ``{rows, cols, data}``. The right
camera's projection carries the baseline: ``P2[0, 3] = -fx * baseline``.

A pair of files rebuilds the rig: ``R = R2^T R1`` and ``T = R2^T (P2[0,3] / fx, P2[1,3] / fy, 0)``;
Q follows from P1 and P2 as in ``cv2.stereoRectify``. Files are data: read with
``yaml.safe_load``; written atomically.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

import numpy as np
import yaml

from rapnet.io.yamlfile import read_yaml_mapping
from rapnet.errors import CalibrationError, FormatError
from rapnet.io.atomic import atomic_write_text
from rapnet.types import StereoCalibration

__all__ = ["camera_info_dict", "save_camera_info", "load_camera_info", "save_stereo_camera_info",
           "load_stereo_camera_info"]

_KEYS = {"image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
         "distortion_coefficients", "rectification_matrix", "projection_matrix", "binning_x",
         "binning_y", "roi"}
_MODELS = {5: "plumb_bob", 8: "rational_polynomial"}
_MAX_VALUES = 64  # the largest camera_info matrix is P (12 values)


def _mat(a: np.ndarray) -> dict:
    a = np.atleast_2d(np.asarray(a, np.float64))
    return {"rows": int(a.shape[0]), "cols": int(a.shape[1]), "data": [float(v) for v in a.ravel()]}


def camera_info_dict(calib: StereoCalibration, camera: int, name: Optional[str] = None) -> dict:
    """The camera_info mapping of camera 1 (left) or 2 (right) of a rectified rig."""
    if camera not in (1, 2):
        raise CalibrationError(f"camera must be 1 (left) or 2 (right), got {camera}")
    if not calib.is_rectified or calib.R1 is None or calib.R2 is None:
        raise CalibrationError("camera_info needs the rectification (R1 R2 P1 P2); rectify the calibration first")
    K, D, R, P = ((calib.K1, calib.D1, calib.R1, calib.P1) if camera == 1
                  else (calib.K2, calib.D2, calib.R2, calib.P2))
    D = np.asarray(D, np.float64).ravel()
    if D.size < 5:
        D = np.concatenate([D, np.zeros(5 - D.size)])
    model = _MODELS.get(D.size)
    if model is None:
        raise CalibrationError(f"camera_info stores 5 (plumb_bob) or 8 (rational_polynomial) "
                               f"distortion coefficients, this camera has {D.size}")
    return {
        "image_width": int(calib.image_size[0]),
        "image_height": int(calib.image_size[1]),
        "camera_name": name or ("left" if camera == 1 else "right"),
        "camera_matrix": _mat(K),
        "distortion_model": model,
        "distortion_coefficients": _mat(D.reshape(1, -1)),
        "rectification_matrix": _mat(R),
        "projection_matrix": _mat(P),
    }


def save_camera_info(path: str | os.PathLike, calib: StereoCalibration, camera: int,
                     name: Optional[str] = None) -> None:
    """Write the camera_info YAML of one camera of ``calib``, atomically."""
    text = yaml.safe_dump(camera_info_dict(calib, camera, name), sort_keys=False, default_flow_style=None)
    atomic_write_text(path, text)


def _read_mat(data: dict, key: str, shape: tuple[int, int], p: Path) -> np.ndarray:
    node = data.get(key)
    if not isinstance(node, dict) or "data" not in node:
        raise CalibrationError(f"{p}: {key!r} is missing or not a {{rows, cols, data}} matrix")
    values = node["data"]
    if (not isinstance(values, list) or len(values) > _MAX_VALUES
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)):
        raise CalibrationError(f"{p}: {key!r} data is not a list of at most {_MAX_VALUES} numbers")
    try:
        arr = np.array(values, np.float64)
    except OverflowError:
        raise CalibrationError(f"{p}: {key!r} holds a number too large for a float") from None
    if not np.isfinite(arr).all():
        raise CalibrationError(f"{p}: {key!r} holds NaN or inf")
    if shape[1] < 0:
        return arr.ravel()
    if arr.size != shape[0] * shape[1]:
        raise CalibrationError(f"{p}: {key!r} needs {shape[0]}x{shape[1]} values, got {arr.size}")
    return arr.reshape(shape)


def load_camera_info(path: str | os.PathLike, image_size: Optional[tuple[int, int]] = None) -> dict:
    """Read one camera_info YAML.

    Args:
        path: the file.
        image_size: if given, (width, height) the file must be for.

    Returns:
        dict with ``K`` (3, 3), ``D`` (k,), ``R`` (3, 3), ``P`` (3, 4), ``image_size``, ``name``.

    Raises:
        FormatError: not YAML / not a mapping. CalibrationError: missing or malformed
        fields, unknown keys, or another resolution than ``image_size``.
    """
    p = Path(path)
    if not p.is_file():
        raise CalibrationError(f"camera_info file not found: {p}")
    data = read_yaml_mapping(p, FormatError, "a camera_info mapping")
    unknown = set(data) - _KEYS
    if unknown:
        raise CalibrationError(f"{p}: unknown keys {sorted(map(str, unknown))}; a camera_info file has {sorted(_KEYS)}")
    size = tuple(data.get(k) for k in ("image_width", "image_height"))
    if not all(isinstance(v, int) and not isinstance(v, bool) and 0 < v <= 1_000_000 for v in size):
        raise CalibrationError(f"{p}: image_width and image_height are required positive integers, "
                               f"got {str(size)[:60]}")
    if image_size is not None and tuple(image_size) != size:
        raise CalibrationError(
            f"{p} is for {size[0]}x{size[1]} images, expected {image_size[0]}x{image_size[1]}; "
            f"use the camera_info of this resolution or recalibrate")
    name = data.get("camera_name", p.stem)
    if not isinstance(name, str):
        raise CalibrationError(f"{p}: camera_name must be text, got {type(name).__name__}")
    return {"K": _read_mat(data, "camera_matrix", (3, 3), p),
            "D": _read_mat(data, "distortion_coefficients", (1, -1), p),
            "R": _read_mat(data, "rectification_matrix", (3, 3), p),
            "P": _read_mat(data, "projection_matrix", (3, 4), p),
            "image_size": size, "name": name}


def save_stereo_camera_info(left_path: str | os.PathLike, right_path: str | os.PathLike,
                            calib: StereoCalibration) -> None:
    """Write ``left.yaml`` / ``right.yaml`` style camera_info files of a rectified rig."""
    save_camera_info(left_path, calib, 1, "left")
    save_camera_info(right_path, calib, 2, "right")


def load_stereo_camera_info(left_path: str | os.PathLike, right_path: str | os.PathLike,
                            image_size: Optional[tuple[int, int]] = None) -> StereoCalibration:
    """Rebuild a rectified rig from the two camera_info files (R, T, Q recovered)."""
    a = load_camera_info(left_path, image_size)
    b = load_camera_info(right_path, image_size)
    if a["image_size"] != b["image_size"]:
        raise CalibrationError(f"{left_path} is for {a['image_size']} images, {right_path} for "
                               f"{b['image_size']}; a pair has one size")
    P1, P2 = a["P"], b["P"]
    fx, fy = P2[0, 0], P2[1, 1]
    if fx <= 0 or fy <= 0:
        raise CalibrationError(f"{right_path}: projection focal lengths must be positive")
    t_rect = np.array([P2[0, 3] / fx, P2[1, 3] / fy, 0.0])
    if t_rect[0] == 0:
        raise CalibrationError(f"{right_path}: P[0,3] = 0, no baseline; is this the right camera's file?")
    R = b["R"].T @ a["R"]
    T = b["R"].T @ t_rect
    tx = t_rect[0]
    cx1, cy1, cx2, f = P1[0, 2], P1[1, 2], P2[0, 2], P1[0, 0]
    Q = np.array([[1, 0, 0, -cx1], [0, 1, 0, -cy1], [0, 0, 0, f], [0, 0, -1.0 / tx, (cx1 - cx2) / tx]])
    try:
        return StereoCalibration(a["K"], a["D"], b["K"], b["D"], R, T, a["image_size"],
                                 R1=a["R"], R2=b["R"], P1=P1, P2=P2, Q=Q)
    except CalibrationError as exc:
        raise CalibrationError(f"{left_path} + {right_path}: {exc}") from None
