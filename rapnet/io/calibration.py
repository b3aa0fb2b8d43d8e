"""Calibration files: OpenCV YAML (cv2.FileStorage) for a whole rig.

The rig file holds ``image_width``, ``image_height``, ``K1 D1 K2 D2 R T`` and, once
rectified, ``R1 R2 P1 P2 Q``; T is in metres. Files are data: read with cv2.FileStorage
or ``yaml.safe_load``, never executed.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from rapnet.errors import CalibrationError
from rapnet.io.atomic import atomic_path
from rapnet.types import StereoCalibration

__all__ = ["load_calibration", "save_calibration"]

_REQUIRED = ("K1", "D1", "K2", "D2", "R", "T")
_OPTIONAL = ("R1", "R2", "P1", "P2", "Q")


def save_calibration(path: str | os.PathLike, calib: StereoCalibration) -> None:
    """Write ``calib`` as OpenCV YAML, atomically."""
    with atomic_path(path, suffix=".yaml") as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
        try:
            fs.write("image_width", int(calib.image_size[0]))
            fs.write("image_height", int(calib.image_size[1]))
            for name in _REQUIRED + _OPTIONAL:
                value = getattr(calib, name)
                if value is not None:
                    arr = np.asarray(value, np.float64)
                    fs.write(name, arr.reshape(-1, 1) if arr.ndim == 1 else arr)
        finally:
            fs.release()


def load_calibration(path: str | os.PathLike) -> StereoCalibration:
    """Read a rig written by :func:`save_calibration` (or by OpenCV's stereo samples).

    Raises :class:`CalibrationError` naming the missing or inconsistent field.
    """
    p = Path(path)
    if not p.is_file():
        raise CalibrationError(f"calibration file not found: {p}")
    try:
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    except cv2.error as exc:
        raise CalibrationError(f"{p}: not an OpenCV YAML/XML calibration file ({exc})") from exc
    if not fs.isOpened():
        raise CalibrationError(f"{p}: cannot be opened as an OpenCV YAML/XML calibration file")
    try:
        values = {}
        for name in _REQUIRED + _OPTIONAL:
            node = fs.getNode(name)
            if node.empty() or node.isNone():
                if name in _REQUIRED:
                    raise CalibrationError(f"{p}: field {name!r} is missing (needs {', '.join(_REQUIRED)})")
                continue
            mat = node.mat()
            if mat is None:
                raise CalibrationError(f"{p}: field {name!r} is not a matrix")
            values[name] = mat
        w = fs.getNode("image_width").real()
        h = fs.getNode("image_height").real()
    finally:
        fs.release()
    if not w or not h:
        raise CalibrationError(f"{p}: image_width and image_height are required")
    return StereoCalibration(image_size=(int(w), int(h)), **values)
