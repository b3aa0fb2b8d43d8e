"""Ground truth from the depth passes: disparities, occlusion mask, the warp check.

* Left disparity ``d = f*b/z_left`` (pixels of the left image, x_right = x_left - d) and
  right disparity ``d_R = f*b/z_right`` (pixels of the right image, x_left = x_right + d_R);
  +inf where nothing was hit (unknown), as the dataset layout stores unknown pixels.
* Non-occluded: a left pixel is visible in the right view when ``x - d`` lies inside the
  right image and the right disparity there (either neighbouring pixel) agrees with ``d``
  within ``tol_px``: for a rectified pair a surface point has the same depth in both views.
* Warp check (as in shared/data/stereo meta.json): mean absolute grey difference between
  the left view and the right view warped with the ground truth, against zero disparity,
  half, double and a 1-px shift.
"""

from __future__ import annotations

import cv2
import numpy as np

from rapnet._cv import per_channel

__all__ = ["depth_to_disparity_inf", "nonoccluded", "warp_right_to_left", "warp_check"]


def depth_to_disparity_inf(depth: np.ndarray, focal_px: float, baseline_m: float) -> np.ndarray:
    """float32 disparity f*b/z; +inf where z is not finite or <= 0."""
    z = np.asarray(depth, np.float64)
    out = np.full(z.shape, np.inf, np.float32)
    ok = np.isfinite(z) & (z > 0)
    out[ok] = (focal_px * baseline_m / z[ok]).astype(np.float32)
    return out


def nonoccluded(disp_left: np.ndarray, disp_right: np.ndarray, tol_px: float = 0.75) -> np.ndarray:
    """Boolean (H, W): left pixels whose match lies in the right image and is not hidden.

    Args:
        disp_left: (H, W) left disparity, +inf/NaN unknown.
        disp_right: (H, W) right disparity (x_left = x_right + d_R), +inf/NaN unknown.
        tol_px: agreement needed between d and the right disparity at x - d.
    """
    h, w = disp_left.shape
    dl = np.asarray(disp_left, np.float64)
    dr = np.where(np.isfinite(disp_right), disp_right, -1e9).astype(np.float64)
    xs = np.arange(w, dtype=np.float64)[None, :] - dl
    ok = np.isfinite(dl) & (xs >= 0) & (xs <= w - 1)
    xs = np.where(ok, xs, 0.0)
    x0 = np.floor(xs).astype(np.int64)
    x1 = np.minimum(x0 + 1, w - 1)
    rows = np.arange(h)[:, None]
    err = np.minimum(np.abs(dr[rows, x0] - dl), np.abs(dr[rows, x1] - dl))
    return ok & (err <= tol_px)


def warp_right_to_left(right: np.ndarray, disp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The right view sampled at x - d (bilinear, cv2.remap), and where that sample exists.

    Args:
        right: (H, W) or (H, W, C) image.
        disp: (H, W) disparity, non-finite = no sample.
    Returns:
        (warped float32 like ``right``, valid bool (H, W)).
    """
    h, w = disp.shape
    xs = np.arange(w, dtype=np.float32)[None, :] - np.asarray(disp, np.float32)
    valid = np.isfinite(xs) & (xs >= 0) & (xs <= w - 1)
    map_x = np.where(valid, xs, -10.0).astype(np.float32)
    map_y = np.broadcast_to(np.arange(h, dtype=np.float32)[:, None], (h, w)).copy()
    warped = per_channel(cv2.remap, np.asarray(right, np.float32), map_x, map_y, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return warped, valid


def _gray(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img, np.float32)
    if img.ndim == 3:
        return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    return img


def warp_check(left: np.ndarray, right: np.ndarray, disp: np.ndarray, mask: np.ndarray | None = None,
               controls: bool = True) -> dict:
    """Photometric error of the ground truth against wrong disparities (grey levels).

    Args:
        left, right: RGB (H, W, 3) or grey images, 0..255.
        disp: (H, W) left disparity, non-finite = unknown.
        mask: optional bool (H, W) of pixels to count (e.g. non-occluded).
        controls: also measure 0.5x and 2x the disparity (a +1 px shift always).
    Returns:
        dict with ``n_valid``, ``mae_gt``, ``mae_zero``, ``ratio`` (gt/zero), and
        ``control`` errors for a +1 px shift (and 0.5x, 2x).
    """
    L, R = _gray(left), _gray(right)
    d = np.where(np.isfinite(disp), disp, np.nan).astype(np.float32)
    base = np.isfinite(d) if mask is None else (np.asarray(mask, bool) & np.isfinite(d))
    cases = {"gt": d, "zero": np.zeros_like(d), "plus1px": d + 1.0}
    if controls:
        cases.update({"0.5": 0.5 * d, "2.0": 2.0 * d})
    warped = {k: warp_right_to_left(R, v) for k, v in cases.items()}
    sel = base.copy()
    for _, v in warped.values():
        sel &= v
    n = int(sel.sum())
    mae = {k: (float(np.abs(L[sel] - w[sel]).mean()) if n else float("nan")) for k, (w, _) in warped.items()}
    return {"n_valid": n, "mae_gt": round(mae["gt"], 4), "mae_zero": round(mae["zero"], 4),
            "ratio": round(mae["gt"] / mae["zero"], 4) if n and mae["zero"] > 0 else None,
            "control": {k: round(v, 4) for k, v in mae.items() if k not in ("gt", "zero")}}
