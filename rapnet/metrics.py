"""Disparity error metrics against ground truth.

Conventions shared by every function here:

* ``est`` and ``gt`` are float (H, W) disparity maps in pixels (a :class:`rapnet.types.Disparity`
  is accepted for ``est``). A non-finite estimate (NaN, +-inf) is **missing**; a non-finite
  ground truth is **unknown** and that pixel is never evaluated.
* ``mask`` (optional, bool (H, W)) restricts the evaluation further, e.g. to non-occluded
  pixels. The evaluated set is ``isfinite(gt) & mask``.
* Rates (bad-N, D1, density) are **percentages** of the evaluated pixels. A missing
  estimate counts as a bad pixel in bad-N and D1, so sparse output pays for its holes.
* EPE, RMSE and MSE (pixels, pixels, pixels^2) are taken over evaluated pixels that have
  an estimate; read them together with ``density``.
* SSIM compares the two maps as images (see :func:`ssim`); missing estimates are filled
  first, by KITTI's background interpolation (:func:`fill_missing`).
* When no pixel is evaluated, every metric is NaN.

>>> gt = np.array([[1.0, 2.0], [3.0, np.nan]])
>>> est = np.array([[1.0, 5.0], [np.nan, 7.0]])
>>> round(bad_pixel_rate(est, gt, 2.0), 2)  # 2 of the 3 known pixels: one off by 3 px, one missing
66.67
"""

from __future__ import annotations

from typing import Optional

import cv2
import numpy as np

from rapnet.errors import ShapeError

__all__ = [
    "BAD_THRESHOLDS",
    "METRIC_KEYS",
    "bad_pixel_rate",
    "density",
    "epe",
    "rmse",
    "mse",
    "d1",
    "ssim",
    "fill_missing",
    "evaluate",
]

BAD_THRESHOLDS: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0)
"""Thresholds (pixels) of the bad-N rates, keyed ``bad_0.5``, ``bad_1``, ``bad_2``, ``bad_4``."""

METRIC_KEYS: tuple[str, ...] = (
    "density", "bad_0.5", "bad_1", "bad_2", "bad_4", "epe", "rmse", "mse", "d1", "ssim",
)
"""The keys :func:`evaluate` returns for all pixels; ``<key>_nonocc`` with a mask."""


def _arrays(est, gt, mask) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check shapes; return (est float64, gt float64, evaluated-pixel mask)."""
    est = getattr(est, "data", est)
    e = np.asarray(est, dtype=np.float64)
    g = np.asarray(gt, dtype=np.float64)
    if g.ndim != 2:
        raise ShapeError(f"ground truth must be a (H, W) disparity map, got shape {g.shape}")
    if e.shape != g.shape:
        raise ShapeError(f"estimate shape {e.shape} differs from ground truth shape {g.shape}")
    valid = np.isfinite(g)
    if mask is not None:
        m = np.asarray(mask)
        if m.shape != g.shape:
            raise ShapeError(f"mask shape {m.shape} differs from ground truth shape {g.shape}")
        valid &= m.astype(bool)
    return e, g, valid


def _abs_err(e: np.ndarray, g: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """|est - gt| on evaluated pixels, +inf where the estimate is missing (1-D)."""
    err = np.abs(e[valid] - g[valid])
    err[~np.isfinite(err)] = np.inf
    return err


def bad_pixel_rate(est, gt, threshold: float, mask: Optional[np.ndarray] = None) -> float:
    """Percentage of evaluated pixels whose estimate is off by more than ``threshold`` px or missing.

    Args:
        est: (H, W) estimated disparity, NaN = missing.
        gt: (H, W) ground-truth disparity, NaN/inf = unknown.
        threshold: error threshold in pixels (strictly greater is bad).
        mask: optional (H, W) bool, restricts the evaluated pixels.

    Returns:
        Percentage in [0, 100]; NaN when no pixel is evaluated.
    """
    e, g, valid = _arrays(est, gt, mask)
    if not valid.any():
        return float("nan")
    return float(100.0 * np.mean(_abs_err(e, g, valid) > threshold))


def d1(est, gt, mask: Optional[np.ndarray] = None) -> float:
    """KITTI D1: percentage of evaluated pixels with error > 3 px *and* > 5 % of gt, or missing."""
    e, g, valid = _arrays(est, gt, mask)
    if not valid.any():
        return float("nan")
    err = _abs_err(e, g, valid)
    bad = (err > 3.0) & (err > 0.05 * np.abs(g[valid]))
    return float(100.0 * np.mean(bad))


def density(est, gt, mask: Optional[np.ndarray] = None) -> float:
    """Percentage of evaluated pixels (known gt, in ``mask``) that have an estimate."""
    e, _, valid = _arrays(est, gt, mask)
    if not valid.any():
        return float("nan")
    return float(100.0 * np.mean(np.isfinite(e[valid])))


def _finite_err(est, gt, mask) -> np.ndarray:
    e, g, valid = _arrays(est, gt, mask)
    err = _abs_err(e, g, valid)
    return err[np.isfinite(err)]


def epe(est, gt, mask: Optional[np.ndarray] = None) -> float:
    """End-point error: mean |est - gt| (px) over evaluated pixels with an estimate."""
    err = _finite_err(est, gt, mask)
    return float(err.mean()) if err.size else float("nan")


def mse(est, gt, mask: Optional[np.ndarray] = None) -> float:
    """Mean squared error (px^2) over evaluated pixels with an estimate."""
    err = _finite_err(est, gt, mask)
    return float(np.mean(err**2)) if err.size else float("nan")


def rmse(est, gt, mask: Optional[np.ndarray] = None) -> float:
    """Root mean squared error (px) over evaluated pixels with an estimate."""
    return float(np.sqrt(mse(est, gt, mask)))


def fill_missing(est: np.ndarray) -> np.ndarray:
    """Fill missing (non-finite) disparities row by row, as KITTI's devkit does.

    Each gap inside a row takes the smaller (background) of the two disparities that
    bound it; a gap touching the image border takes its one neighbour. A row without any
    estimate becomes 0 (no depth at all).

    Args:
        est: (H, W) disparity, NaN = missing.

    Returns:
        float64 (H, W) with every pixel finite.

    >>> fill_missing(np.array([[np.nan, 4.0, np.nan, np.nan, 2.0, np.nan]]))
    array([[4., 4., 2., 2., 2., 2.]])
    """
    e = np.array(est, dtype=np.float64)
    ok = np.isfinite(e)
    h, w = e.shape
    cols = np.broadcast_to(np.arange(w), (h, w))
    # index of the last valid pixel at or before x, and of the first at or after x
    prev = np.maximum.accumulate(np.where(ok, cols, -1), axis=1)
    nxt = np.minimum.accumulate(np.where(ok, cols, w)[:, ::-1], axis=1)[:, ::-1]
    rows = np.arange(h)[:, None]
    left = np.where(prev >= 0, e[rows, np.clip(prev, 0, w - 1)], np.inf)
    right = np.where(nxt < w, e[rows, np.clip(nxt, 0, w - 1)], np.inf)
    filled = np.minimum(left, right)
    filled[~np.isfinite(filled)] = 0.0
    return np.where(ok, e, filled)


def ssim(est, gt, mask: Optional[np.ndarray] = None, sigma: float = 1.5) -> float:
    """Structural similarity of the estimated and true disparity maps.

    Wang et al. (2004) SSIM with an 11x11 Gaussian window (``sigma`` px), computed as
    a *masked* (normalised) convolution so that unknown ground truth never enters the
    local statistics: means, variances and covariance at each pixel are Gaussian-weighted
    over neighbours with known gt only. Missing estimates are filled by
    :func:`fill_missing` first, so holes are judged by what a consumer would interpolate.
    The dynamic range ``L`` is the range of the known ground truth (at least 1 px),
    ``C1 = (0.01 L)^2``, ``C2 = (0.03 L)^2``. The SSIM map is averaged over evaluated pixels.

    Returns:
        SSIM in [-1, 1] (1 = identical); NaN when no pixel is evaluated.
    """
    e, g, valid = _arrays(est, gt, mask)
    if not valid.any():
        return float("nan")
    known = np.isfinite(g)
    x = np.where(known, fill_missing(e), 0.0)
    y = np.where(known, g, 0.0)
    w = known.astype(np.float64)
    gv = g[known]
    L = max(float(gv.max() - gv.min()), 1.0)
    c1, c2 = (0.01 * L) ** 2, (0.03 * L) ** 2

    def blur(a: np.ndarray) -> np.ndarray:
        return cv2.GaussianBlur(a, (11, 11), sigma, borderType=cv2.BORDER_REFLECT)

    wsum = np.maximum(blur(w), 1e-12)
    mx, my = blur(w * x) / wsum, blur(w * y) / wsum
    vx = np.maximum(blur(w * x * x) / wsum - mx * mx, 0.0)
    vy = np.maximum(blur(w * y * y) / wsum - my * my, 0.0)
    cxy = blur(w * x * y) / wsum - mx * my
    smap = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
    return float(smap[valid].mean())


def _all_metrics(est, gt, mask) -> dict[str, float]:
    out = {"density": density(est, gt, mask)}
    for t in BAD_THRESHOLDS:
        out[f"bad_{t:g}"] = bad_pixel_rate(est, gt, t, mask)
    out.update(epe=epe(est, gt, mask), rmse=rmse(est, gt, mask), mse=mse(est, gt, mask),
               d1=d1(est, gt, mask), ssim=ssim(est, gt, mask))
    return out


def evaluate(est, gt, nonocc: Optional[np.ndarray] = None) -> dict[str, float]:
    """Every metric on all known pixels, and on non-occluded ones when a mask is given.

    Args:
        est: (H, W) estimated disparity (array or Disparity), NaN = missing.
        gt: (H, W) ground truth, NaN/inf = unknown.
        nonocc: optional (H, W) bool, True = visible in both views.

    Returns:
        ``{key: value}`` for every key of :data:`METRIC_KEYS`, plus ``<key>_nonocc``
        when ``nonocc`` is given. Rates in %, errors in px (MSE px^2).
    """
    out = _all_metrics(est, gt, None)
    if nonocc is not None:
        out.update({f"{k}_nonocc": v for k, v in _all_metrics(est, gt, nonocc).items()})
    return out
