"""Calibration files: OpenCV FileStorage YAML (or XML / JSON) for a whole rig.

The rig file holds ``image_width``, ``image_height``, ``K1 D1 K2 D2 R T`` and, once
rectified, ``R1 R2 P1 P2 Q``; T is in metres. Files are written with ``cv2.FileStorage``
(so every OpenCV tool reads them) but read with rapnet's own strict reader:
``yaml.safe_load`` with the ``!!opencv-matrix`` tag (YAML and JSON layouts) or
ElementTree (XML layout). OpenCV's own parser is not given files from users: a mutated
YAML file made it abort the whole process (heap corruption) or raise ``SystemError``.

Errors: :class:`~rapnet.errors.FormatError` when the file is not readable as such a
file (not UTF-8 text, not YAML/XML, not a mapping, too large), and
:class:`~rapnet.errors.CalibrationError` when a field is missing, of the wrong kind or
size, not finite, or the rig is inconsistent; both name the file.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from rapnet.errors import CalibrationError, FormatError
from rapnet.io.atomic import atomic_path
from rapnet.types import StereoCalibration

__all__ = ["load_calibration", "save_calibration", "read_opencv_storage"]

_REQUIRED = ("K1", "D1", "K2", "D2", "R", "T")
_OPTIONAL = ("R1", "R2", "P1", "P2", "Q")
MAX_FILE_BYTES = 1 << 20
"""Largest calibration file read (a rig file is a few kB)."""
_MAX_MATRIX_VALUES = 64  # the largest rig matrix is Q (16 values); 14 distortion coefficients at most


class _Matrix(dict):
    """The mapping of an ``opencv-matrix`` node (rows, cols, dt, data), not yet checked."""


class _CvLoader(yaml.SafeLoader):
    """SafeLoader that knows OpenCV's ``!!opencv-matrix`` tag (nothing else is added)."""


def _construct_matrix(loader: yaml.SafeLoader, node: yaml.Node) -> _Matrix:
    if not isinstance(node, yaml.MappingNode):
        raise yaml.constructor.ConstructorError(None, None, "!!opencv-matrix must be a mapping", node.start_mark)
    return _Matrix(loader.construct_mapping(node, deep=True))


_CvLoader.add_constructor("tag:yaml.org,2002:opencv-matrix", _construct_matrix)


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


def _read_text(p: Path) -> str:
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise FormatError(f"{p}: {size} bytes is too large for a calibration file (limit {MAX_FILE_BYTES})")
        raw = p.read_bytes()
    except OSError as exc:
        raise FormatError(f"cannot read calibration file {p}: {exc.strerror or exc}") from exc
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FormatError(f"{p}: not a text file (byte {exc.start} is not UTF-8); expected OpenCV YAML/XML") from exc


def _parse_yaml(text: str, p: Path) -> Any:
    # OpenCV starts its YAML with "%YAML:1.0" (4.x) or "%YAML 1.2" (5.x); PyYAML knows neither
    lines = text.splitlines()
    while lines and lines[0].lstrip().startswith("%"):
        lines.pop(0)
    try:
        return yaml.load("\n".join(lines), Loader=_CvLoader)  # noqa: S506 - a SafeLoader subclass
    except (yaml.YAMLError, ValueError, TypeError, RecursionError) as exc:
        what = str(exc).replace("\n", " ")
        raise FormatError(f"{p}: not a valid OpenCV YAML calibration file ({what})") from exc


def _xml_value(el: ET.Element) -> Any:
    if el.get("type_id") == "opencv-matrix":
        parts = {c.tag: (c.text or "").strip() for c in el}
        m = _Matrix(parts)
        if "data" in parts:
            m["data"] = parts["data"].split()
        return m
    text = (el.text or "").strip()
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def _parse_xml(text: str, p: Path) -> dict:
    try:
        root = ET.fromstring(text)
    except (ET.ParseError, ValueError, RecursionError) as exc:
        raise FormatError(f"{p}: not a valid OpenCV XML calibration file ({exc})") from exc
    if root.tag != "opencv_storage":
        raise FormatError(f"{p}: XML root is <{root.tag}>, an OpenCV storage file has <opencv_storage>")
    return {el.tag: _xml_value(el) for el in root}


def read_opencv_storage(path: str | os.PathLike) -> dict:
    """The top-level mapping of an OpenCV FileStorage file (YAML, JSON or XML layout).

    Matrix nodes come back as mappings with ``rows``, ``cols``, ``dt`` and ``data``
    (unchecked); other values as YAML/XML scalars.

    Raises:
        FormatError: unreadable, not UTF-8, too large, not valid YAML/XML, or not a mapping.
    """
    p = Path(path)
    text = _read_text(p)
    data = _parse_xml(text, p) if text.lstrip().startswith("<") else _parse_yaml(text, p)
    if not isinstance(data, dict):
        raise FormatError(f"{p}: expected a mapping of calibration fields at the top level, "
                          f"got {type(data).__name__}")
    return data


def _number(v: Any) -> float:
    """A YAML/XML scalar as float (OpenCV spells non-finite values .Nan / .Inf)."""
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise ValueError
    if isinstance(v, str):
        s = v.strip().lower().replace(".nan", "nan").replace(".inf", "inf")
        return float(s)
    return float(v)


def _dim(m: dict, key: str, p: Path, name: str) -> int:
    v = m.get(key)
    if isinstance(v, str) and v.strip().isdigit():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= _MAX_MATRIX_VALUES:
        raise CalibrationError(f"{p}: field {name!r}: {key} must be an integer in [1, {_MAX_MATRIX_VALUES}], "
                               f"got {_short(v)}")
    return v


def _matrix(value: Any, p: Path, name: str) -> np.ndarray:
    """A checked float64 matrix (rows, cols) from an opencv-matrix node or a flat list."""
    if isinstance(value, _Matrix):
        rows, cols = _dim(value, "rows", p, name), _dim(value, "cols", p, name)
        data = value.get("data")
    elif isinstance(value, list):
        rows, cols, data = 1, len(value), value
    else:
        raise CalibrationError(f"{p}: field {name!r} is not a matrix (got {type(value).__name__})")
    if not isinstance(data, list) or len(data) != rows * cols:
        n = len(data) if isinstance(data, list) else type(data).__name__
        raise CalibrationError(f"{p}: field {name!r} needs a list of {rows}x{cols} numbers as data, got {n}")
    try:
        arr = np.array([_number(v) for v in data], np.float64).reshape(rows, cols)
    except (ValueError, OverflowError):
        raise CalibrationError(f"{p}: field {name!r} holds a value that is not a number") from None
    if not np.isfinite(arr).all():
        raise CalibrationError(f"{p}: field {name!r} holds NaN or inf")
    return arr


def _size(data: dict, key: str, p: Path) -> int:
    v = data.get(key)
    try:
        ok = not isinstance(v, bool) and float(v).is_integer() and 1 <= float(v) <= 1_000_000
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise CalibrationError(f"{p}: image_width and image_height are required positive integers, "
                               f"{key} is {_short(v)}")
    return int(float(v))


def _short(v: Any) -> str:
    s = repr(v) if isinstance(v, (int, float, str, type(None))) else type(v).__name__
    return s if len(s) <= 40 else s[:37] + "..."


def load_calibration(path: str | os.PathLike) -> StereoCalibration:
    """Read a rig written by :func:`save_calibration` (or by OpenCV's stereo samples).

    Raises:
        CalibrationError: the file is missing, or a field is missing, malformed, not
            finite or inconsistent (the message names it).
        FormatError: the file is not an OpenCV YAML/XML/JSON storage file.
    """
    p = Path(path)
    if not p.is_file():
        raise CalibrationError(f"calibration file not found: {p}")
    data = read_opencv_storage(p)
    values = {}
    for name in _REQUIRED + _OPTIONAL:
        if data.get(name) is None:
            if name in _REQUIRED:
                raise CalibrationError(f"{p}: field {name!r} is missing (needs {', '.join(_REQUIRED)})")
            continue
        values[name] = _matrix(data[name], p, name)
    size = (_size(data, "image_width", p), _size(data, "image_height", p))
    try:
        return StereoCalibration(image_size=size, **values)
    except CalibrationError as exc:
        raise CalibrationError(f"{p}: {exc}") from None
