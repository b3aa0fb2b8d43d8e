"""Images and disparity pictures: 8-bit views, 16-bit disparity PNG, colour maps."""

from __future__ import annotations

import os
import struct
from pathlib import Path

import cv2
import numpy as np

from rapnet.errors import FormatError, ShapeError
from rapnet.io.atomic import atomic_path
from rapnet.io.pfm import read_pfm, write_pfm

__all__ = [
    "read_image",
    "write_image",
    "read_disparity",
    "write_disparity",
    "read_disparity_png",
    "write_disparity_png",
    "colorize_disparity",
    "write_disparity_color",
    "to_gray_float",
]


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}  # colour type -> samples per pixel
_DEFLATE_MAX_RATIO = 1032  # deflate never expands a stream by more than this
MAX_IMAGE_PIXELS = 1 << 30
"""Largest image read (OpenCV's own default limit, CV_IO_MAX_IMAGE_PIXELS)."""


def _check_png_header(raw: bytes, p: Path) -> None:
    """Refuse a PNG whose header is broken or promises more pixels than its bytes can hold.

    Checked before OpenCV sees the file, which would otherwise allocate the full image
    the header declares (gigabytes for a forged 40-byte file) before finding it truncated.
    """
    if len(raw) < 33 or raw[12:16] != b"IHDR":
        raise FormatError(f"cannot decode image {p}: truncated PNG (no image header)")
    w, h = struct.unpack(">II", raw[16:24])
    depth, colour = raw[24], raw[25]
    channels = _PNG_CHANNELS.get(colour)
    if channels is None or depth not in (1, 2, 4, 8, 16) or w == 0 or h == 0:
        raise FormatError(f"cannot decode image {p}: bad PNG header ({w}x{h}, bit depth {depth}, "
                          f"colour type {colour})")
    if w * h > MAX_IMAGE_PIXELS:
        raise FormatError(f"cannot decode image {p}: PNG header says {w}x{h} pixels, more than the "
                          f"{MAX_IMAGE_PIXELS} read")
    if h * ((w * channels * depth + 7) // 8 + 1) > _DEFLATE_MAX_RATIO * len(raw):
        raise FormatError(f"cannot decode image {p}: PNG header says {w}x{h} pixels, more than a "
                          f"{len(raw)}-byte file can hold (truncated or corrupt)")


def read_image(path: str | os.PathLike, gray: bool = False) -> np.ndarray:
    """Read an image as OpenCV holds it (uint8 BGR or grey). Raises FormatError if unreadable."""
    p = Path(path)
    if not p.is_file():
        raise FormatError(f"image not found: {p}")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise FormatError(f"cannot read image {p}: {exc.strerror or exc}") from exc
    if raw.startswith(_PNG_SIGNATURE):
        _check_png_header(raw, p)
    try:
        img = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        raise FormatError(f"cannot decode image {p}: {str(exc).strip().splitlines()[-1]}") from exc
    if img is None:
        raise FormatError(f"cannot decode image {p} (truncated or not an image)")
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return img


def write_image(path: str | os.PathLike, img: np.ndarray) -> None:
    """Write an image atomically; the format follows the file suffix."""
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), img):
            raise FormatError(f"OpenCV could not write {path} (unknown suffix or bad array)")


def to_gray_float(img: np.ndarray) -> np.ndarray:
    """Grey float32 image in the value range of the input (0..255 for uint8)."""
    if img.ndim == 3:
        if img.shape[2] == 1:
            img = img[:, :, 0]
        else:
            img = cv2.cvtColor(img.astype(np.float32), cv2.COLOR_BGR2GRAY)
    return img.astype(np.float32, copy=False)


def write_disparity_png(path: str | os.PathLike, disp: np.ndarray) -> None:
    """16-bit PNG, value = round(d * 256), 0 = invalid (the KITTI encoding).

    Disparities must lie in [0, 255.996]; NaN and d <= 0 are written as 0 (invalid).
    """
    d = np.asarray(disp, dtype=np.float32)
    if d.ndim != 2:
        raise ShapeError(f"disparity must be (H, W), got {d.shape}")
    finite = np.isfinite(d)
    if finite.any() and float(d[finite].max()) * 256 > 65535:
        raise FormatError(
            f"disparity {float(d[finite].max()):.1f} does not fit a 16-bit PNG (max 255.99); use PFM"
        )
    out = np.zeros(d.shape, np.uint16)
    ok = finite & (d > 0)
    out[ok] = np.clip(np.round(d[ok] * 256.0), 1, 65535).astype(np.uint16)
    write_image(path, out)


def read_disparity_png(path: str | os.PathLike) -> np.ndarray:
    """Read a 16-bit disparity PNG (value/256, 0 = invalid) as float32 with NaN holes."""
    raw = read_image(path)
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise FormatError(
            f"{path}: expected a 16-bit single-channel disparity PNG, got {raw.dtype} {raw.shape}"
        )
    d = raw.astype(np.float32) / 256.0
    d[raw == 0] = np.nan
    return d


def read_disparity(path: str | os.PathLike) -> np.ndarray:
    """Read a disparity map (PFM or 16-bit PNG) as float32 with NaN for invalid.

    PFM's +inf (unknown, as Middlebury writes it) becomes NaN.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".pfm":
        d = read_pfm(path)
        if d.ndim != 2:
            raise FormatError(f"{path}: a disparity PFM must be single channel (Pf)")
        d = d.copy()
        d[~np.isfinite(d)] = np.nan
        return d
    if suffix == ".png":
        return read_disparity_png(path)
    raise FormatError(f"{path}: disparity files are .pfm or 16-bit .png, not {suffix!r}")


def write_disparity(path: str | os.PathLike, disp: np.ndarray) -> None:
    """Write a disparity map by suffix: .pfm (float, NaN kept) or .png (16-bit)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".pfm":
        write_pfm(path, np.asarray(disp, np.float32))
    elif suffix == ".png":
        write_disparity_png(path, disp)
    else:
        raise FormatError(f"{path}: write disparity as .pfm or .png (16-bit), not {suffix!r}")


def colorize_disparity(
    disp: np.ndarray, vmin: float | None = None, vmax: float | None = None, colormap: int = cv2.COLORMAP_TURBO
) -> np.ndarray:
    """A BGR uint8 picture of a disparity map: near = warm, far = cool, invalid = black."""
    d = np.asarray(disp, dtype=np.float32)
    finite = np.isfinite(d)
    if vmin is None:
        vmin = float(np.percentile(d[finite], 1)) if finite.any() else 0.0
    if vmax is None:
        vmax = float(np.percentile(d[finite], 99)) if finite.any() else 1.0
    scale = 255.0 / max(vmax - vmin, 1e-6)
    u8 = np.zeros(d.shape, np.uint8)
    u8[finite] = np.clip((d[finite] - vmin) * scale, 0, 255).astype(np.uint8)
    out = cv2.applyColorMap(u8, colormap)
    out[~finite] = 0
    return out


def write_disparity_color(path: str | os.PathLike, disp: np.ndarray, vmin=None, vmax=None) -> None:
    """Write the colour-mapped picture of a disparity map (8-bit, for people, not data)."""
    write_image(path, colorize_disparity(disp, vmin, vmax))
