"""Rigid transforms in files: a 4x4 matrix in YAML or JSON (``T_base_cam``, ``T_tool_cam``)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import yaml

from rapnet.errors import FormatError

__all__ = ["load_transform"]


def load_transform(path: str | os.PathLike) -> np.ndarray:
    """A 4x4 rigid transform (e.g. ``T_base_cam``) from a YAML or JSON file: a 4x4 list, or a
    mapping with key ``T``, ``matrix`` or ``T_base_cam``.

    Raises:
        FormatError: missing file, not valid YAML/JSON, not a finite 4x4 matrix, or not
            rigid (rotation not orthonormal, last row not 0 0 0 1).
    """
    p = Path(path)
    if not p.is_file():
        raise FormatError(f"transform file {p} not found")
    try:
        raw = json.loads(p.read_text()) if p.suffix == ".json" else yaml.safe_load(p.read_text())
    except (ValueError, yaml.YAMLError, UnicodeDecodeError) as exc:
        raise FormatError(f"{p}: not valid {'JSON' if p.suffix == '.json' else 'YAML'} ({exc})") from None
    if isinstance(raw, dict):
        raw = next((raw[k] for k in ("T", "matrix", "T_base_cam") if k in raw), None)
    try:
        T = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise FormatError(f"{p}: expected a 4x4 matrix of numbers") from None
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise FormatError(f"{p}: expected a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not (np.allclose(R @ R.T, np.eye(3), atol=1e-4) and np.linalg.det(R) > 0 and np.allclose(T[3], [0, 0, 0, 1])):
        raise FormatError(f"{p}: not a rigid transform (rotation not orthonormal, or last row not 0 0 0 1)")
    return T
