"""A coloured calibration sphere located by stereo: the hand-eye target on the arm's tool.

The sphere (e.g. 9 mm, matt magenta, a colour no brick has) is found as the largest round
blob of its colour (an HSV threshold) in the rectified left image, then in the right image
along the same rows and only over the disparities of the depths searched. The outline of
a sphere projects to (nearly) a circle around the projection of its centre, so the two
blob centroids (sub-pixel, weighted by how strongly each pixel has the colour) give the
centre's disparity directly: no depth of the surface, no correction for the radius.

Checks that turn a wrong blob into a clear :class:`MarkerNotFound` rather than a wrong
point: the blob is round (not cut by an edge or half hidden), its rows agree in both
images (rectified: the same object), its depth lies in the range, and its size fits a
sphere of the given radius at that depth.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import cv2
import numpy as np

from rapnet.config_build import build_dataclass
from rapnet.errors import CalibrationError, ConfigError, ShapeError
from rapnet.io.yamlfile import read_yaml_mapping
from rapnet.types import StereoCalibration, check_pair_images

__all__ = ["MarkerConfig", "MarkerBlob", "MarkerFix", "MarkerNotFound", "load_marker_config",
           "default_marker_config_path", "find_blob", "find_blobs", "locate_marker"]

_CONFIGS = Path(__file__).resolve().parent.parent / "configs" / "perception"


class MarkerNotFound(CalibrationError):
    """The marker is not seen (or not trusted) in this stereo pair; the message says why."""


@dataclass(frozen=True)
class MarkerConfig:
    """How the marker is found (``configs/perception/marker.yaml``).

    Attributes:
        hue_deg: (lo, hi) hue range, degrees 0..360 (lo > hi wraps through red).
        min_saturation, min_value: least HSV saturation and value, 0..1.
        min_area_px: least blob area in the left image, pixels.
        min_fill: least blob area / area of its enclosing circle (a cut or half-hidden
            sphere is not round).
        max_row_diff_px: largest row difference of the two centroids (rectified pair).
        z_range_m: (near, far) depths searched, metres.
        size_tolerance: the blob's radius may differ from ``f * radius / z`` by this
            fraction.
        max_area_ratio: largest ratio of the two blobs' areas (a sphere partly hidden
            from one camera shows less of itself there).
    """

    hue_deg: tuple[float, float] = (285.0, 325.0)
    min_saturation: float = 0.55
    min_value: float = 0.3
    min_area_px: int = 12
    min_fill: float = 0.72
    max_row_diff_px: float = 1.5
    z_range_m: tuple[float, float] = (0.1, 0.6)
    size_tolerance: float = 0.4
    max_area_ratio: float = 1.25

    def __post_init__(self) -> None:
        h = tuple(float(v) for v in self.hue_deg)
        if len(h) != 2 or not all(0.0 <= v <= 360.0 for v in h):
            raise ConfigError(f"marker hue_deg: expected [lo, hi] within 0..360, got {self.hue_deg!r}")
        z = tuple(float(v) for v in self.z_range_m)
        if len(z) != 2 or not 0 < z[0] < z[1]:
            raise ConfigError(f"marker z_range_m: expected 0 < near < far, got {self.z_range_m!r}")
        for k in ("min_saturation", "min_value", "min_fill"):
            if not 0.0 <= float(getattr(self, k)) <= 1.0:
                raise ConfigError(f"marker {k}: expected 0..1, got {getattr(self, k)}")
        if not self.max_area_ratio > 1:
            raise ConfigError(f"marker max_area_ratio: expected > 1, got {self.max_area_ratio}")
        if self.min_area_px < 1 or not self.max_row_diff_px > 0 or not 0 < self.size_tolerance < 1:
            raise ConfigError("marker: min_area_px >= 1, max_row_diff_px > 0 and size_tolerance in (0, 1) needed")
        object.__setattr__(self, "hue_deg", h)
        object.__setattr__(self, "z_range_m", z)


def default_marker_config_path() -> Path:
    return _CONFIGS / "marker.yaml"


def load_marker_config(path: str | os.PathLike | None = None) -> MarkerConfig:
    """Read a marker config (default ``configs/perception/marker.yaml``).

    Raises:
        ConfigError: missing file, unknown keys, bad values.
    """
    p = Path(path) if path is not None else default_marker_config_path()
    if not p.is_file():
        raise ConfigError(f"marker config {p} not found")
    return build_dataclass(MarkerConfig, read_yaml_mapping(p, ConfigError, "a marker config mapping"), str(p))


@dataclass
class MarkerBlob:
    """A blob of the marker's colour: sub-pixel centroid (u, v), area (pixels), the radius
    of its enclosing circle (pixels), its fill (area / circle area), its bounding box."""

    u: float
    v: float
    area: int
    radius_px: float
    fill: float
    box: tuple[int, int, int, int]


@dataclass
class MarkerFix:
    """The marker's centre (3,) in the left rectified camera frame (metres), its blobs in
    both images and their disparity (pixels)."""

    centre_cam_m: np.ndarray
    left: MarkerBlob
    right: MarkerBlob
    disparity: float


def _weights(image_bgr: np.ndarray, cfg: MarkerConfig) -> np.ndarray:
    """Membership (H, W) float32 0..1: 1 well inside the colour, fading to 0 at its limits."""
    hsv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV_FULL).astype(np.float32)
    hue = hsv[..., 0] * (360.0 / 256.0)
    lo, hi = cfg.hue_deg
    in_hue = (hue >= lo) & (hue <= hi) if lo <= hi else (hue >= lo) | (hue <= hi)
    s, v = hsv[..., 1] / 255.0, hsv[..., 2] / 255.0
    ws = np.clip((s - cfg.min_saturation) / max(1e-6, 1.0 - cfg.min_saturation) * 4.0, 0, 1)
    wv = np.clip((v - cfg.min_value) / max(1e-6, 1.0 - cfg.min_value) * 4.0, 0, 1)
    return np.where(in_hue & (s >= cfg.min_saturation) & (v >= cfg.min_value), np.maximum(ws * wv, 1e-3), 0.0
                    ).astype(np.float32)


def find_blobs(image_bgr: np.ndarray, cfg: MarkerConfig, rows: Optional[tuple[float, float]] = None,
               cols: Optional[tuple[float, float]] = None, limit: int = 50) -> list[MarkerBlob]:
    """Blobs of the marker's colour, largest first (at most ``limit``, each of at least
    ``cfg.min_area_px`` pixels), optionally only within ``rows`` / ``cols`` (pixel ranges).

    Args:
        image_bgr: uint8 (H, W, 3) BGR, or the float32 (H, W) colour membership of one.
    """
    if image_bgr.ndim == 2 and image_bgr.dtype == np.float32:
        w = image_bgr.copy()
    elif image_bgr.ndim != 3 or image_bgr.shape[2] != 3 or image_bgr.dtype != np.uint8:
        raise ShapeError(f"marker search needs a uint8 (H, W, 3) BGR image, got {image_bgr.dtype} {image_bgr.shape}")
    else:
        w = _weights(image_bgr, cfg)
    H, W = w.shape
    if rows is not None:
        r0, r1 = max(0, int(math.floor(rows[0]))), min(H, int(math.ceil(rows[1])) + 1)
        w[:r0], w[r1:] = 0, 0
    if cols is not None:
        c0, c1 = max(0, int(math.floor(cols[0]))), min(W, int(math.ceil(cols[1])) + 1)
        w[:, :c0], w[:, c1:] = 0, 0
    n, lab, stats, _ = cv2.connectedComponentsWithStats((w > 0).astype(np.uint8), connectivity=8)
    order = [k for k in 1 + np.argsort(-stats[1:, cv2.CC_STAT_AREA]) if stats[k, cv2.CC_STAT_AREA] >= cfg.min_area_px]
    out = []
    for k in order[:limit]:
        area = int(stats[k, cv2.CC_STAT_AREA])
        x, y, bw, bh = (int(v) for v in stats[k, :4])
        own = lab[y:y + bh, x:x + bw] == k
        sub = np.where(own, w[y:y + bh, x:x + bw], 0.0)
        ys, xs = np.mgrid[y:y + bh, x:x + bw]
        total = float(sub.sum())
        u, v = float((sub * xs).sum() / total), float((sub * ys).sum() / total)
        pts = (np.column_stack(np.nonzero(own)[::-1]) + [x, y]).astype(np.float32)
        (_, _), rad = cv2.minEnclosingCircle(pts)
        rad = float(rad) + 0.5     # the circle through the pixels' outer edges
        out.append(MarkerBlob(u, v, area, rad, float(area / (math.pi * rad * rad)), (x, y, bw, bh)))
    return out


def find_blob(image_bgr: np.ndarray, cfg: MarkerConfig, rows: Optional[tuple[float, float]] = None,
              cols: Optional[tuple[float, float]] = None) -> Optional[MarkerBlob]:
    """The largest blob of :func:`find_blobs`, or None."""
    b = find_blobs(image_bgr, cfg, rows, cols, limit=1)
    return b[0] if b else None


def locate_marker(left: np.ndarray, right: np.ndarray, calib: StereoCalibration, radius_m: float,
                  cfg: Optional[MarkerConfig] = None) -> MarkerFix:
    """The marker sphere's centre in the left rectified camera frame, from one rectified pair.

    Args:
        left, right: uint8 (H, W, 3) BGR rectified images.
        calib: the rectified rig (focal length, baseline, principal points).
        radius_m: the sphere's radius, metres (checks the blob's size).
        cfg: finding and checking (default :class:`MarkerConfig`).

    Raises:
        MarkerNotFound: no blob, no partner blob in the right image, not round, rows that
            disagree, a depth out of range or a size that fits no such sphere (the message
            names which, with the figures).
    """
    cfg = cfg or MarkerConfig()
    check_pair_images(left, right)
    cands = find_blobs(left, cfg)
    if not cands:
        raise MarkerNotFound(f"no blob of the marker colour (hue {cfg.hue_deg[0]:.0f}..{cfg.hue_deg[1]:.0f} deg, "
                             f">= {cfg.min_area_px} px) in the left image: is the marker in view and lit?")
    round_ = [b for b in cands if b.fill >= cfg.min_fill]
    if not round_:
        b = cands[0]
        raise MarkerNotFound(f"no round blob of the marker colour: the largest, at ({b.u:.1f}, {b.v:.1f}), has fill "
                             f"{b.fill:.2f} < {cfg.min_fill} (cut by the image edge or partly hidden)")
    right_w = _weights(right, cfg)
    why = []
    for bl in round_[:10]:
        try:
            return _pair_up(bl, right_w, calib, radius_m, cfg)
        except MarkerNotFound as exc:
            why.append(str(exc))
    raise MarkerNotFound(why[0] + (f" ({len(why) - 1} other round blob(s) of the colour failed too)" if len(why) > 1 else ""))


def _pair_up(bl: MarkerBlob, right_w: np.ndarray, calib: StereoCalibration, radius_m: float,
             cfg: MarkerConfig) -> MarkerFix:
    """The marker's fix from its left blob ``bl``: its partner in the right image, checked."""
    f, B = calib.focal_px, calib.baseline_m
    cx, cy = calib.principal_point
    doffs = float(calib.P1[0, 2] - calib.P2[0, 2]) if calib.P1 is not None and calib.P2 is not None else 0.0
    d_lo, d_hi = f * B / cfg.z_range_m[1], f * B / cfg.z_range_m[0]
    pad = bl.radius_px + cfg.max_row_diff_px + 1
    br = find_blob(right_w, cfg, rows=(bl.v - pad, bl.v + pad),
                   cols=(bl.u - doffs - d_hi - pad, bl.u - doffs - d_lo + pad))
    if br is None:
        raise MarkerNotFound(f"the marker is seen in the left image at ({bl.u:.1f}, {bl.v:.1f}) but not in the right "
                             f"one at depths {cfg.z_range_m[0]:.2f}..{cfg.z_range_m[1]:.2f} m (hidden from it?)")
    if br.fill < cfg.min_fill:
        raise MarkerNotFound(f"the marker blob in the right image is not round (fill {br.fill:.2f}): partly hidden")
    ratio = max(bl.area, br.area) / min(bl.area, br.area)
    if ratio > cfg.max_area_ratio:
        raise MarkerNotFound(f"the marker shows {bl.area} px in the left image and {br.area} px in the right "
                             f"(ratio {ratio:.2f} > {cfg.max_area_ratio}): partly hidden from one camera")
    if abs(bl.v - br.v) > cfg.max_row_diff_px:
        raise MarkerNotFound(f"the marker blobs lie on rows {bl.v:.2f} (left) and {br.v:.2f} (right), more than "
                             f"{cfg.max_row_diff_px} px apart: not the same object, or the pair is not rectified")
    d = bl.u - br.u - doffs
    z = f * B / d if d > 0 else math.inf
    if not cfg.z_range_m[0] <= z <= cfg.z_range_m[1]:
        raise MarkerNotFound(f"the marker's disparity {d:.2f} px puts it at {z:.3f} m, outside "
                             f"{cfg.z_range_m[0]:.2f}..{cfg.z_range_m[1]:.2f} m")
    expect = f * radius_m / z
    got = math.sqrt(bl.area / math.pi)
    if abs(got / expect - 1) > cfg.size_tolerance:
        raise MarkerNotFound(f"the blob's radius {got:.1f} px at {z:.3f} m fits no {2000 * radius_m:.0f} mm sphere "
                             f"({expect:.1f} px expected): another object of the marker's colour?")
    v = 0.5 * (bl.v + br.v)
    centre = np.array([(bl.u - cx) * z / f, (v - cy) * z / f, z])
    return MarkerFix(centre, bl, br, float(d))
