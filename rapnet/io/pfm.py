"""PFM (Portable Float Map) files, as Middlebury and the SceneFlow sets store disparity.

Header: ``Pf`` (grey) or ``PF`` (colour), ``width height``, and a scale whose sign gives
the byte order (negative = little endian). Rows are stored bottom to top.
"""

from __future__ import annotations

import os
import re

import numpy as np

from rapnet.errors import FormatError, ShapeError
from rapnet.io.atomic import atomic_write_bytes

__all__ = ["read_pfm", "write_pfm", "encode_pfm"]

_HEADER = re.compile(rb"^(P[Ff])\s+(\d+)\s+(\d+)\s+([-+0-9.eE]+)\s")


def read_pfm(path: str | os.PathLike) -> np.ndarray:
    """Read a PFM file into a float32 array, rows top to bottom.

    Returns (H, W) for ``Pf`` and (H, W, 3) for ``PF``. Values are returned as stored
    (+inf stays +inf). Raises :class:`FormatError` naming the file for a bad header, a
    file shorter than its header promises, or one that cannot be read. The header's
    size is checked against the file's before any pixel is read.
    """
    try:
        with open(path, "rb") as fh:
            head = fh.read(256)
            m = _HEADER.match(head)
            if m is None:
                raise FormatError(f"{path}: not a PFM file (expected header 'Pf'/'PF', width, height, scale)")
            kind, w, h, scale_s = m.group(1), int(m.group(2)), int(m.group(3)), m.group(4)
            try:
                scale = float(scale_s)
            except ValueError as exc:
                raise FormatError(f"{path}: bad PFM scale {scale_s!r}") from exc
            if scale == 0 or not np.isfinite(scale):
                raise FormatError(f"{path}: PFM scale is {scale_s.decode()!r} (a finite non-zero number "
                                  f"whose sign gives the byte order)")
            if w == 0 or h == 0:
                raise FormatError(f"{path}: PFM header says {w}x{h}: an empty image")
            channels = 3 if kind == b"PF" else 1
            count = w * h * channels
            need, have = count * 4, os.fstat(fh.fileno()).st_size - m.end()
            if have < need:
                raise FormatError(
                    f"{path}: truncated PFM: header says {w}x{h}x{channels} floats ({need} bytes), "
                    f"file holds {have} bytes of data"
                )
            fh.seek(m.end())
            body = fh.read(need)
    except OSError as exc:
        raise FormatError(f"cannot read PFM file {path}: {exc.strerror or exc}") from exc
    if len(body) < need:  # the file shrank while being read
        raise FormatError(f"{path}: truncated PFM: {len(body)} of {need} data bytes")
    dtype = "<f4" if scale < 0 else ">f4"
    data = np.frombuffer(body, dtype=dtype, count=count).astype(np.float32)
    shape = (h, w, 3) if channels == 3 else (h, w)
    return np.ascontiguousarray(np.flipud(data.reshape(shape)))


def encode_pfm(array: np.ndarray, little_endian: bool = True) -> bytes:
    """The bytes of a PFM file holding ``array`` ((H, W) or (H, W, 3), rows top to bottom)."""
    arr = np.asarray(array)
    if arr.ndim == 2:
        kind = b"Pf"
    elif arr.ndim == 3 and arr.shape[2] == 3:
        kind = b"PF"
    else:
        raise ShapeError(f"PFM holds (H, W) or (H, W, 3) arrays, got shape {arr.shape}")
    h, w = arr.shape[:2]
    dtype = "<f4" if little_endian else ">f4"
    scale = b"-1.0" if little_endian else b"1.0"
    body = np.flipud(arr.astype(np.float32)).astype(dtype).tobytes()
    return kind + b"\n" + f"{w} {h}\n".encode() + scale + b"\n" + body


def write_pfm(path: str | os.PathLike, array: np.ndarray, little_endian: bool = True) -> None:
    """Write ``array`` as a PFM file, atomically. NaN and inf are stored as they are."""
    atomic_write_bytes(path, encode_pfm(array, little_endian))
