"""Checkerboard boards and corner detection with subpixel refinement.

A board is named by its *inner* corners, as OpenCV counts them: a board of 10 x 7
squares has 9 x 6 inner corners (``Board(9, 6, square_m)``). Object points lie in the
board plane z = 0, corner ``(i, j)`` at ``(i * square, j * square, 0)`` metres, in the
row-major order OpenCV returns the image corners (i fastest).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Optional, Sequence

import cv2
import numpy as np

from rapnet.errors import ConfigError, ShapeError
from rapnet.types import check_image

__all__ = ["Board", "detect_corners", "board_size_hint", "orient_like", "check_views_consistent"]

_METHODS = ("auto", "sb", "classic")


@dataclass(frozen=True)
class Board:
    """A checkerboard.

    Attributes:
        cols: inner corners per row (OpenCV ``patternSize.width``), >= 3.
        rows: inner corners per column (``patternSize.height``), >= 3.
        square_m: side of one square in metres (> 0).
    """

    cols: int
    rows: int
    square_m: float

    def __post_init__(self) -> None:
        if self.cols < 3 or self.rows < 3:
            raise ConfigError(
                f"a board needs at least 3x3 inner corners, got {self.cols}x{self.rows}"
            )
        if not self.square_m > 0:
            raise ConfigError(f"square size must be positive metres, got {self.square_m}")

    @classmethod
    def parse(cls, size: str, square_m: float) -> "Board":
        """A board from text like ``"9x6"`` (inner corners) and a square size in metres."""
        m = re.fullmatch(r"\s*(\d+)\s*[xX*]\s*(\d+)\s*", str(size))
        if not m:
            raise ConfigError(f"board size must look like 9x6 (inner corners), got {size!r}")
        return cls(int(m.group(1)), int(m.group(2)), float(square_m))

    @property
    def pattern_size(self) -> tuple[int, int]:
        """(cols, rows) as OpenCV's ``patternSize``."""
        return (self.cols, self.rows)

    @property
    def n_corners(self) -> int:
        return self.cols * self.rows

    def object_points(self) -> np.ndarray:
        """Corner positions on the board, float32 (N, 3) metres, row-major (i fastest)."""
        j, i = np.mgrid[0 : self.rows, 0 : self.cols]
        pts = np.stack([i.ravel(), j.ravel(), np.zeros(self.n_corners)], axis=1)
        return (pts * self.square_m).astype(np.float32)


def _gray_u8(img: np.ndarray) -> np.ndarray:
    check_image(img, "calibration view")
    if img.ndim == 3:
        img = img[:, :, 0] if img.shape[2] == 1 else cv2.cvtColor(img[:, :, :3], cv2.COLOR_BGR2GRAY)
    if img.dtype == np.uint8:
        return img
    if img.dtype.kind == "f":
        hi = 255.0 if float(img.max()) > 1.0 else 1.0  # float views in 0..1 or 0..255
    else:
        hi = float(np.iinfo(img.dtype).max)
    return np.clip(np.round(img.astype(np.float32) * (255.0 / hi)), 0, 255).astype(np.uint8)


def _classic(gray: np.ndarray, size: tuple[int, int]) -> Optional[np.ndarray]:
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(gray, size, flags=flags)
    return _refine(gray, corners, size) if ok else None


def _refine(gray: np.ndarray, corners: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """cornerSubPix with a window sized to the corner spacing."""
    corners = np.ascontiguousarray(corners.reshape(-1, 1, 2), dtype=np.float32)
    # Half-window about a third of the smallest corner spacing, within 2..11 px.
    pts = corners.reshape(size[1], size[0], 2)
    spacing = min(
        float(np.linalg.norm(np.diff(pts, axis=1), axis=2).min()),
        float(np.linalg.norm(np.diff(pts, axis=0), axis=2).min()),
    )
    win = int(np.clip(spacing / 3.0, 2, 11))
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    corners = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1), crit)
    return corners.reshape(-1, 2)


def _sb(gray: np.ndarray, size: tuple[int, int]) -> Optional[np.ndarray]:
    flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY
    ok, corners = cv2.findChessboardCornersSB(gray, size, flags=flags)
    return _refine(gray, corners, size) if ok else None


def detect_corners(img: np.ndarray, board: Board, method: str = "auto") -> Optional[np.ndarray]:
    """Find the inner corners of ``board`` in one view, refined to subpixel accuracy.

    Args:
        img: (H, W) or (H, W, 3) image, uint8 or float.
        board: the board to look for.
        method: ``"classic"`` (findChessboardCorners), ``"sb"`` (findChessboardCornersSB,
            sector based) or ``"auto"`` (classic, then sb); corners of either are refined
            with cornerSubPix (on these views it halves the sb detector's error).

    Returns:
        float32 (N, 2) pixel coordinates in OpenCV's row-major order, or None when the
        whole board was not found.
    """
    if method not in _METHODS:
        raise ConfigError(f"corner method must be one of {_METHODS}, got {method!r}")
    gray = _gray_u8(img)
    size = board.pattern_size
    found = None
    if method in ("auto", "classic"):
        found = _classic(gray, size)
    if found is None and method in ("auto", "sb"):
        found = _sb(gray, size)
    return None if found is None else found.astype(np.float32)


def board_size_hint(img: np.ndarray, board: Board) -> Optional[str]:
    """Look for boards of neighbouring sizes in a view where ``board`` was not found.

    Returns a sentence for an error message (e.g. the board counted in squares instead
    of inner corners), or None when no other size is found either.
    """
    gray = _gray_u8(img)
    c, r = board.cols, board.rows
    for cc, rr in ((c - 1, r - 1), (r, c), (c + 1, r + 1), (c - 1, r), (c, r - 1), (c + 1, r), (c, r + 1)):
        if cc < 3 or rr < 3 or (cc, rr) == (c, r):
            continue
        ok, _ = cv2.findChessboardCorners(gray, (cc, rr), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_FAST_CHECK)
        if not ok:
            ok, _ = cv2.findChessboardCornersSB(gray, (cc, rr), flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            return (
                f"a {cc}x{rr} board was found instead; --board counts inner corners "
                f"(squares - 1 each way): use --board {cc}x{rr}"
            )
    return None


def orient_like(reference: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Return ``corners`` in the order of ``reference`` when the detector reversed them.

    OpenCV may number the corners of one view from the opposite end (a 180 degree
    rotation of the order). Two cameras of one rig see the board alike, so the direction
    from the first to the last corner must agree; if it points the other way the order
    is reversed.

    Args:
        reference: (N, 2) corners of the same board in the other camera.
        corners: (N, 2) corners to orient.
    """
    if reference.shape != corners.shape:
        raise ShapeError(f"corner sets differ in shape: {reference.shape} vs {corners.shape}")
    a = reference[-1] - reference[0]
    b = corners[-1] - corners[0]
    return corners[::-1].copy() if float(np.dot(a, b)) < 0 else corners


def check_views_consistent(names: Sequence[str], shapes: Sequence[tuple]) -> None:
    """Raise ShapeError naming the first view whose size differs from the first one."""
    if not shapes:
        return
    first = shapes[0][:2]
    for name, shp in zip(names, shapes):
        if shp[:2] != first:
            raise ShapeError(
                f"view {name} is {shp[1]}x{shp[0]} but {names[0]} is {first[1]}x{first[0]}; "
                f"all calibration views of both cameras must have the same size"
            )
