"""Photometric calibration between the two cameras of a rig.

Two cameras rarely agree on brightness: different exposure, gain, lens transmission.
Many matching costs (SAD, SSD, census less so) suffer from it. The correction maps the
*right* image onto the left one's grey levels, estimated once and applied with the
rectification:

* ``gain_offset``: ``left ~ gain * right + offset`` per channel, fitted by least squares
  (with one round of outlier trimming) on corresponding samples, e.g. the centres of the
  checkerboard squares in the calibration views (:func:`fit_from_board_views`).
* ``histogram``: a 256-entry lookup table matching the right image's cumulative
  histogram to the left one's (:func:`fit_histogram`); needs no correspondences but
  assumes both views see mostly the same scene.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import cv2
import numpy as np

from rapnet._cv import per_channel
from rapnet.calib.corners import Board
from rapnet.errors import FormatError, ShapeError, ValueRangeError
from rapnet.io.atomic import atomic_write_text

__all__ = ["PhotometricCorrection", "fit_gain_offset", "sample_square_centres", "fit_from_board_views",
           "fit_histogram", "save_photometric", "load_photometric"]


@dataclass(frozen=True)
class PhotometricCorrection:
    """A grey-level map applied to the right image to match the left camera.

    Attributes:
        gain, offset: per channel (length 1 or 3); used when ``lut`` is None.
        lut: optional float (256,) table, right level -> left level (histogram method).
    """

    gain: tuple[float, ...] = (1.0,)
    offset: tuple[float, ...] = (0.0,)
    lut: Optional[tuple[float, ...]] = None

    def __post_init__(self) -> None:
        if len(self.gain) != len(self.offset) or len(self.gain) not in (1, 3):
            raise ValueRangeError(f"gain and offset need 1 or 3 equal-length entries, got "
                                  f"{len(self.gain)} and {len(self.offset)}")
        if not all(np.isfinite(self.gain)) or not all(g > 0 for g in self.gain):
            raise ValueRangeError(f"gains must be finite and positive, got {self.gain}")
        if self.lut is not None and len(self.lut) != 256:
            raise ValueRangeError(f"lut must have 256 entries, got {len(self.lut)}")

    @property
    def method(self) -> str:
        return "histogram" if self.lut is not None else "gain_offset"

    def apply(self, img: np.ndarray) -> np.ndarray:
        """Correct a right image (numpy (H, W) or (H, W, C), grey levels 0..255).

        Returns the same dtype; uint8 results are rounded and clipped to 0..255.
        """
        x = img.astype(np.float32)
        if self.lut is not None:
            out = np.interp(x, np.arange(256, dtype=np.float32), np.asarray(self.lut, np.float32))
            out = out.astype(np.float32)
        else:
            g = np.asarray(self.gain, np.float32)
            o = np.asarray(self.offset, np.float32)
            if x.ndim == 3 and len(g) == 1:
                g, o = g[0], o[0]
            elif x.ndim == 2 and len(g) != 1:
                raise ShapeError(f"a grey image needs a 1-channel correction, this one has {len(g)}")
            out = x * g + o
        if img.dtype == np.uint8:
            return np.clip(np.round(out), 0, 255).astype(np.uint8)
        return out.astype(img.dtype, copy=False)

    def apply_torch(self, t):
        """Correct a (B, C, H, W) float tensor of grey levels 0..255."""
        import torch

        if self.lut is not None:
            lut = torch.as_tensor(self.lut, dtype=t.dtype, device=t.device)
            x = t.clamp(0, 255)
            i0 = x.floor().clamp(max=254).long()
            frac = x - i0.to(t.dtype)
            return lut[i0] * (1 - frac) + lut[i0 + 1] * frac
        g = torch.as_tensor(self.gain, dtype=t.dtype, device=t.device).view(1, -1, 1, 1)
        o = torch.as_tensor(self.offset, dtype=t.dtype, device=t.device).view(1, -1, 1, 1)
        return t * g + o


def fit_gain_offset(left_vals: np.ndarray, right_vals: np.ndarray, trim_sigma: float = 3.0) -> PhotometricCorrection:
    """Fit ``left ~ gain * right + offset`` per channel.

    Args:
        left_vals, right_vals: corresponding grey levels, (N,) or (N, C).
        trim_sigma: after a first fit, samples with residuals beyond this many robust
            standard deviations (1.4826 MAD) are left out of a second fit.
    """
    a = np.asarray(left_vals, np.float64)
    b = np.asarray(right_vals, np.float64)
    if a.shape != b.shape:
        raise ShapeError(f"left and right samples differ in shape: {a.shape} vs {b.shape}")
    a = a.reshape(len(a), -1)
    b = b.reshape(len(b), -1)
    if len(a) < 2:
        raise ValueRangeError(f"need at least 2 samples to fit gain and offset, got {len(a)}")
    gains, offsets = [], []
    for c in range(a.shape[1]):
        x, y = b[:, c], a[:, c]
        if np.ptp(x) < 1e-6:
            raise ValueRangeError("right samples have a single grey level; gain is not observable")
        keep = np.ones(len(x), bool)
        for _ in range(2):
            g, o = np.polyfit(x[keep], y[keep], 1)
            res = y - (g * x + o)
            med = np.median(res[keep])
            mad = 1.4826 * np.median(np.abs(res[keep] - med))
            keep = np.abs(res - med) <= max(trim_sigma * mad, 1e-9)
        gains.append(float(g))
        offsets.append(float(o))
    return PhotometricCorrection(tuple(gains), tuple(offsets))


def sample_square_centres(img: np.ndarray, corners: np.ndarray, board: Board) -> np.ndarray:
    """Mean grey level inside each inner square of a detected board.

    Args:
        img: (H, W) or (H, W, C) view.
        corners: (N, 2) corners of ``board`` in this view.

    Returns:
        float (M, C) with M = (cols - 1) * (rows - 1) square centres.
    """
    g = corners.reshape(board.rows, board.cols, 2).astype(np.float64)
    centres = (g[:-1, :-1] + g[1:, :-1] + g[:-1, 1:] + g[1:, 1:]).reshape(-1, 2) / 4.0
    spacing = float(np.median(np.linalg.norm(np.diff(g, axis=1), axis=2)))
    k = max(1, int(spacing / 4)) * 2 + 1  # odd box well inside the square
    box = per_channel(cv2.blur, img.astype(np.float32), (k, k))
    if box.ndim == 2:
        box = box[:, :, None]
    xi = np.clip(np.round(centres[:, 0]).astype(int), 0, img.shape[1] - 1)
    yi = np.clip(np.round(centres[:, 1]).astype(int), 0, img.shape[0] - 1)
    return box[yi, xi].astype(np.float64)


def fit_from_board_views(left: Sequence[np.ndarray], right: Sequence[np.ndarray],
                         corners_left: Sequence[np.ndarray], corners_right: Sequence[np.ndarray],
                         board: Board) -> PhotometricCorrection:
    """Gain/offset fit on the square centres of calibration views seen by both cameras."""
    if not (len(left) == len(right) == len(corners_left) == len(corners_right)) or not left:
        raise ShapeError(f"need equal, non-zero numbers of views and corner sets, got {len(left)}, "
                         f"{len(right)}, {len(corners_left)}, {len(corners_right)}")
    a = np.vstack([sample_square_centres(i, c, board) for i, c in zip(left, corners_left)])
    b = np.vstack([sample_square_centres(i, c, board) for i, c in zip(right, corners_right)])
    return fit_gain_offset(a, b)


def fit_histogram(left: np.ndarray, right: np.ndarray) -> PhotometricCorrection:
    """A lookup table matching the right image's grey-level histogram to the left one's.

    Args:
        left, right: uint8 (H, W) grey images (rectified views of one scene).
    """
    if left.dtype != np.uint8 or right.dtype != np.uint8 or left.ndim != 2 or right.ndim != 2:
        raise ShapeError(f"histogram matching needs uint8 grey images, got {left.dtype}{left.shape} "
                         f"and {right.dtype}{right.shape}")
    cl = np.cumsum(np.bincount(left.ravel(), minlength=256)).astype(np.float64)
    cr = np.cumsum(np.bincount(right.ravel(), minlength=256)).astype(np.float64)
    cl /= cl[-1]
    cr /= cr[-1]
    lut = np.interp(cr, cl, np.arange(256, dtype=np.float64))
    return PhotometricCorrection(lut=tuple(float(v) for v in lut))


def save_photometric(path: str | os.PathLike, corr: PhotometricCorrection) -> None:
    """Write a correction as JSON, atomically."""
    data = {"method": corr.method, "gain": list(corr.gain), "offset": list(corr.offset),
            "lut": list(corr.lut) if corr.lut is not None else None}
    atomic_write_text(path, json.dumps(data, indent=1) + "\n")


def load_photometric(path: str | os.PathLike) -> PhotometricCorrection:
    """Read a correction written by :func:`save_photometric`."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise FormatError(f"{p}: not a photometric correction JSON file ({exc})") from exc
    unknown = set(data) - {"method", "gain", "offset", "lut"}
    if unknown:
        raise FormatError(f"{p}: unknown keys {sorted(unknown)}")
    lut = data.get("lut")
    return PhotometricCorrection(tuple(data.get("gain", [1.0])), tuple(data.get("offset", [0.0])),
                                 tuple(lut) if lut is not None else None)
