"""PLY point clouds (binary little endian, x y z float32 and optional r g b uint8)."""

from __future__ import annotations

import os

import numpy as np

from rapnet.errors import FormatError, ShapeError
from rapnet.io.atomic import atomic_write_bytes

__all__ = ["write_ply", "read_ply"]


def write_ply(path: str | os.PathLike, points: np.ndarray, colors: np.ndarray | None = None) -> None:
    """Write N points (N, 3) metres, optional colours (N, 3) uint8 RGB, as binary PLY.

    Rows with a non-finite coordinate are dropped.
    """
    pts = np.asarray(points, dtype=np.float32).reshape(-1, 3) if np.size(points) else np.zeros((0, 3), np.float32)
    if np.asarray(points).shape[-1] != 3:
        raise ShapeError(f"points must be (N, 3), got {np.asarray(points).shape}")
    keep = np.isfinite(pts).all(axis=1)
    pts = pts[keep]
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    props = "property float x\nproperty float y\nproperty float z\n"
    if colors is not None:
        col = np.asarray(colors, dtype=np.uint8).reshape(-1, 3)
        if col.shape[0] != keep.shape[0]:
            raise ShapeError(f"{col.shape[0]} colours for {keep.shape[0]} points")
        col = col[keep]
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        props += "property uchar red\nproperty uchar green\nproperty uchar blue\n"
    rec = np.empty(len(pts), dtype=fields)
    rec["x"], rec["y"], rec["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    if colors is not None:
        rec["red"], rec["green"], rec["blue"] = col[:, 0], col[:, 1], col[:, 2]
    header = f"ply\nformat binary_little_endian 1.0\nelement vertex {len(pts)}\n{props}end_header\n"
    atomic_write_bytes(path, header.encode("ascii") + rec.tobytes())


def read_ply(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a PLY written by :func:`write_ply`: (points (N,3) float32, colours (N,3) uint8 or None)."""
    with open(path, "rb") as fh:
        raw = fh.read()
    end = raw.find(b"end_header\n")
    if not raw.startswith(b"ply\n") or end < 0:
        raise FormatError(f"{path}: not a PLY file")
    header = raw[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        raise FormatError(f"{path}: only binary little-endian PLY is read")
    n = next(int(l.split()[2]) for l in header if l.startswith("element vertex"))
    has_color = any(l.endswith(" red") for l in header)
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if has_color:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    dt = np.dtype(fields)
    body = raw[end + len(b"end_header\n"):]
    if len(body) < n * dt.itemsize:
        raise FormatError(f"{path}: truncated PLY ({len(body)} of {n * dt.itemsize} bytes)")
    rec = np.frombuffer(body, dtype=dt, count=n)
    pts = np.stack([rec["x"], rec["y"], rec["z"]], axis=1)
    col = np.stack([rec["red"], rec["green"], rec["blue"]], axis=1) if has_color else None
    return pts, col
