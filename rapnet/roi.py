"""ROI matching: disparity of one bounding box over the disparities its depth range allows.

The handover talk's idea: once an object is detected and tracked, match only its box, and
only the disparities of the depths it can be at, ``d = T*f/z``:
``d in [floor(T*f/z_max), ceil(T*f/z_min)]``. The left image is cut to the box plus a
*margin* (the context the method reads: its window or receptive field, and what its
refinement steps read), the right image to the same rows and the columns those pixels
can match, and the result is put back in full-image coordinates (NaN outside the box).

Exactness: inside the box the result equals the full-frame result of the same method over
the same disparity range whenever the chain is local (a window or learned cost, WTA,
subpixel, uniqueness, LR check, median: :func:`chain_margin` sums their reach). SGM paths,
graph cuts and row-wise hole filling see the whole image: in a crop their paths start at
the crop's border, so their results differ near the box edges (``extra_margin`` widens
the crop to push that effect outward; how much it takes is measured in
docs/performance.md, with the ROI path's times). The learned costs normalise each image
by its mean and std: the ``luo-onnx`` ROI path normalises with the full frame's
statistics (exact); the torch ``luo`` cost normalises the crop (close, not equal).

For ``luo-onnx`` the ROI path computes features only on the left window and on the right
columns it reaches (:meth:`rapnet.runtime.cost.OnnxLuoCost.region_volume`; their context
comes from the full images, so the window needs no margin for the tower), and runs the
preset's optimiser and refinement on that volume
(:meth:`rapnet.stereo.StereoMatcher.optimise` with the region's first column): SGM
chains through one fused pass (:func:`rapnet.optim.sgm.sgm_winners`: sweeps, winners,
subpixel and the right view, no float volume; the same winners as the general chain,
tested). Its LR check sees the right pixels left of the region too, and an ``lr_check``
with ``roi_margin: false`` (the ``luo-onnx-roi`` preset) adds no columns for the check
at all (see :func:`chain_margin`); near the box's sides that check differs from the
full frame's, which costs little bad-2 inside the box (docs/performance.md).

>>> import numpy as np
>>> from rapnet.stereo import StereoMatcher
>>> img = np.random.default_rng(0).integers(0, 255, (40, 80), np.uint8)
>>> left, right = img[:, :-4], img[:, 4:]          # right = left shifted by 4 px
>>> r = match_roi(StereoMatcher.from_preset("sad"), left, right, (30, 10, 20, 15), 2, 9)
>>> float(np.nanmedian(r.disparity.data)), int(np.isfinite(r.disparity.data).sum())
(4.0, 300)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from rapnet.errors import ValueRangeError
from rapnet.types import Disparity, StereoCalibration, check_pair_images

__all__ = ["BoxError", "DepthRangeError", "Box", "Margin", "RoiResult", "check_box",
           "disparity_search_range", "chain_margin", "region_windows", "onnx_cost", "match_roi",
           "match_roi_depth"]


class BoxError(ValueRangeError):
    """A bounding box is empty, malformed or leaves the image."""


class DepthRangeError(ValueRangeError):
    """A depth range is empty, non-positive, or outside what the rig can resolve."""


@dataclass(frozen=True)
class Box:
    """A box in the left image, pixels: columns [x, x + w), rows [y, y + h)."""

    x: int
    y: int
    w: int
    h: int

    def __post_init__(self) -> None:
        for k in ("x", "y", "w", "h"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer, float)) or not float(v).is_integer():
                raise BoxError(f"box {k} must be an integer number of pixels, got {v!r}")
            object.__setattr__(self, k, int(v))
        if self.w <= 0 or self.h <= 0:
            raise BoxError(f"box is empty: width {self.w}, height {self.h} (both must be >= 1)")


def check_box(box, shape: tuple[int, int]) -> Box:
    """The box ``(x, y, w, h)`` (or a :class:`Box`) checked against an image of ``shape`` (H, W)."""
    if not isinstance(box, Box):
        try:
            box = Box(*box)
        except TypeError:
            raise BoxError(f"a box is (x, y, w, h), got {box!r}") from None
    H, W = int(shape[0]), int(shape[1])
    if box.x < 0 or box.y < 0 or box.x + box.w > W or box.y + box.h > H:
        raise BoxError(
            f"box x={box.x}, y={box.y}, w={box.w}, h={box.h} leaves the {W}x{H} image "
            f"(need 0 <= x, x + w <= {W}, 0 <= y, y + h <= {H}); clip it to the image first"
        )
    return box


def disparity_search_range(calib: StereoCalibration, z_min: float, z_max: float,
                           width: Optional[int] = None) -> tuple[int, int]:
    """Integer disparities ``[d_min, d_max)`` covering depths [z_min, z_max] metres.

    ``d_min = floor(T*f / z_max)``, ``d_max = ceil(T*f / z_min) + 1`` (one past the largest).

    Raises:
        DepthRangeError: ``not 0 < z_min < z_max``; every depth maps below one pixel of
            disparity (too far for this rig); or the nearest depth needs a disparity that
            does not fit the image width (closer than the rig can see in both views).
    """
    if not (isinstance(z_min, (int, float)) and isinstance(z_max, (int, float))) or not 0 < z_min < z_max \
            or not math.isfinite(z_max):
        raise DepthRangeError(f"need finite 0 < z_min < z_max (metres), got z_min={z_min}, z_max={z_max}")
    lo, hi = calib.disparity_range(float(z_min), float(z_max))
    d_min, d_top = int(math.floor(lo)), int(math.ceil(hi))
    width = calib.image_size[0] if width is None else int(width)
    tf = calib.baseline_m * calib.focal_px
    if hi < 1.0:
        raise DepthRangeError(
            f"depths [{z_min}, {z_max}] m are beyond the rig's reach: T*f = {tf:.4g} px*m gives "
            f"disparities below 1 px (depth resolves only for z < {tf:.3g} m)"
        )
    if d_top >= width:
        raise DepthRangeError(
            f"z_min = {z_min} m needs disparity {hi:.1f} px, which does not fit the {width} px "
            f"wide image; the nearest depth both cameras see is about {tf / (width - 1):.3g} m"
        )
    return d_min, d_top + 1


@dataclass(frozen=True)
class Margin:
    """Context pixels around the box: left and right of it, and above/below it."""

    left: int
    right: int
    vertical: int


def _cost_reach(cost) -> tuple[int, int]:
    """(horizontal, vertical) half-window of a configured cost."""
    from rapnet.cost import cost_parameters
    from rapnet.cost.window import parse_window

    params = {**cost_parameters(cost.name), **dict(cost.params)}
    if cost.name in ("luo", "luo-onnx"):
        if cost.name == "luo-onnx":  # the model file says (no torch on this path)
            from rapnet.runtime.cost import default_model
            from rapnet.runtime.session import open_model

            model = params.get("model") or default_model(params.get("preset") or "luo9n")
            r = open_model(model).receptive_field
        else:
            from rapnet.nets.luo import PRESETS  # the preset table only; rapnet.nets.luo needs torch

            r = PRESETS[params.get("preset") or "luo9n"].receptive_field
        k = r // 2 + int(params.get("aggregate") or 1) // 2
        return k, k
    hx = hy = 0
    for key in ("window", "aggregate"):
        if params.get(key) is not None:
            wh, ww = parse_window(params[key])
            # local means inside the window sum: the window's reach counts twice
            twice = int(key == "window" and (cost.name in ("zsad", "lssad") or bool(params.get("zero_mean"))))
            hy, hx = hy + (wh // 2) * (1 + twice), hx + (ww // 2) * (1 + twice)
    return hx, hy


def chain_margin(config, d_min: int, d_max: int, extra: int = 0) -> Margin:
    """Columns/rows of the left image around the box that a local chain reads.

    With this margin (and every right pixel those left pixels can match) the chain's
    result inside the box equals its full-frame result.

    Args:
        config: a :class:`rapnet.stereo_config.StereoConfig`.
        d_min, d_max: the disparity range searched. The LR check of a box pixel reads the
            right pixel ``x - d`` (up to ``d_max - 1`` to the left) and that pixel's
            matches (up to ``d_max - d_min - 1`` to the right of the box pixel); an
            ``lr_check`` with ``roi_margin: false`` adds nothing: it checks against the
            right view the region itself sees (right pixels whose matches leave the region
            compete among fewer candidates, so near the box's sides it differs from the
            full frame's check), for a region as small as the box.
        extra: pixels added on every side (for SGM / graph cuts / hole filling, which are
            not local: it moves their border effects away from the box).
    """
    hx, hy = _cost_reach(config.cost)
    left = right = hx
    vertical = hy
    for step in config.refine:
        if step.name == "lr_check" and step.roi_margin:
            left, right = left + d_max - 1, right + d_max - d_min - 1
        elif step.name == "median":
            left, right, vertical = left + step.size // 2, right + step.size // 2, vertical + step.size // 2
    return Margin(left + extra, right + extra, vertical + extra)


@dataclass
class RoiResult:
    """Disparity of a box in full-image coordinates, and how it was computed.

    Attributes:
        disparity: (H, W) of the full image; NaN outside the box.
        box: the box matched.
        d_min, d_max: the disparity range searched.
        left_window, right_window: (x, y, w, h) of the crops that were matched.
        timings: seconds of "crop", "match", "total".
        unary: with ``unary=True`` on a ``luo-onnx`` preset, the (H, W) winner-take-all
            disparity (parabola sub-pixel) of the same cost volume before SGM, NaN outside the
            box; else None.
    """

    disparity: Disparity
    box: Box
    d_min: int
    d_max: int
    left_window: tuple[int, int, int, int]
    right_window: tuple[int, int, int, int]
    timings: dict
    unary: Optional[np.ndarray] = None


def _onnx_margin(config, m: Margin, extra: int = 0) -> Margin:
    """The ROI region's margin for ``luo-onnx``: :func:`chain_margin`'s without the tower's reach.

    The region's features read their context from the full images
    (:meth:`~rapnet.runtime.cost.OnnxLuoCost.region_volume`), so the region needs only
    the aggregation window's and the refinement steps' pixels around the box.
    """
    p = dict(config.cost.params)
    from rapnet.runtime.cost import default_model
    from rapnet.runtime.session import open_model

    half = open_model(p.get("model") or default_model(p.get("preset") or "luo9n")).half
    return Margin(max(0, m.left - half) + extra, max(0, m.right - half) + extra, max(0, m.vertical - half) + extra)


def region_windows(box: Box, m: Margin, shape: tuple[int, int], d_min: int,
                   d_max: int) -> tuple[tuple[int, int, int, int], tuple[int, int]]:
    """The ``luo-onnx`` ROI region: the left window (x, y, w, h) and the right columns [r0, r1) it reaches.

    The box plus the margin, clipped to the image; widened to ``d_max`` columns where it
    is narrower (the chain checks that the range fits the region's width).
    """
    H, W = int(shape[0]), int(shape[1])
    lx0, lx1 = max(0, box.x - m.left), min(W, box.x + box.w + m.right)
    if lx1 - lx0 < d_max:
        lx0 = max(0, lx1 - d_max)
        lx1 = min(W, lx0 + d_max)
    y0, y1 = max(0, box.y - m.vertical), min(H, box.y + box.h + m.vertical)
    return (lx0, y0, lx1 - lx0, y1 - y0), (max(0, lx0 - (d_max - 1)), min(W, lx1 - d_min))


def onnx_cost(matcher):
    """The :class:`~rapnet.runtime.cost.OnnxLuoCost` of a ``luo-onnx`` matcher's configured cost."""
    from rapnet.runtime.cost import OnnxLuoCost

    p = dict(matcher.config.cost.params)
    return OnnxLuoCost(p.get("model"), p.get("preset", "luo9n"), p.get("threads"),
                       p.get("output", "neg_log_softmax"), p.get("scale", 1.0), p.get("block", 64),
                       p.get("aggregate", 1), p.get("census", 0), p.get("census_weight", 1.0))


def _onnx_region(matcher, left, right, box: Box, d_min: int, d_max: int, m: Margin, unary: bool = False):
    """luo-onnx: features only where needed, then the preset's chain on the region volume
    (and, with ``unary``, the volume's own sub-pixel winners)."""
    W = left.shape[1]
    cost = onnx_cost(matcher)
    (lx0, y0, w, h), (r0, r1) = region_windows(box, m, left.shape[:2], d_min, d_max)
    L, R = matcher.prepare(left, right)
    row_max = np.empty(h, np.float32)
    cv = cost.region_volume(L, R, (lx0, y0, w, h), (r0, r1), d_min, d_max, row_max=row_max)
    ranges = cost.region_ranges(w, lx0, (r0, r1), W, d_min, d_max)
    region = np.ascontiguousarray(L[y0:y0 + h, lx0:lx0 + w])
    wta = None
    if unary:  # before optimise, which may work on the volume in place
        from rapnet.optim.refine import subpixel
        from rapnet.optim.wta import wta_index

        wta = subpixel(cv, wta_index(cv))
    disp = matcher.optimise(cv, region, x0=lx0, cap=float(row_max.max()), ranges=ranges).data
    return disp, (lx0, y0, w, h), (r0, y0, r1 - r0, h), wta


def match_roi(matcher, left: np.ndarray, right: np.ndarray, box, d_min: int, d_max: int,
              extra_margin: int = 0, margin: Optional[Margin] = None, unary: bool = False) -> RoiResult:
    """Disparity of ``box`` over disparities ``[d_min, d_max)``, in full-image coordinates.

    Args:
        matcher: a :class:`rapnet.stereo.StereoMatcher` (any preset, classical or learned).
        left, right: the full rectified images (same shape).
        box: (x, y, w, h) in the left image, or a :class:`Box`.
        d_min, d_max: integer disparities searched (e.g. from :func:`disparity_search_range`).
        extra_margin: pixels of context added on every side (see the module docstring).
        margin: explicit context instead of :func:`chain_margin`'s.
        unary: also return the cost's own winners (:attr:`RoiResult.unary`; ``luo-onnx`` only).

    Returns:
        :class:`RoiResult`; its disparity is NaN outside the box.

    Raises:
        BoxError: an empty box or one that leaves the image. ValueRangeError: a bad range.
    """
    t0 = time.perf_counter()
    check_pair_images(left, right)
    H, W = left.shape[:2]
    box = check_box(box, (H, W))
    if isinstance(d_min, bool) or not float(d_min).is_integer() or not float(d_max).is_integer():
        raise ValueRangeError(f"disparities must be integers, got [{d_min}, {d_max})")
    d_min, d_max = int(d_min), int(d_max)
    if not 0 <= d_min < d_max <= W:
        raise ValueRangeError(f"need 0 <= d_min < d_max <= image width {W}, got [{d_min}, {d_max})")
    onnx = matcher.config.cost.name == "luo-onnx"
    m = margin or chain_margin(matcher.config, d_min, d_max, extra_margin)
    if onnx and margin is None:  # the features' context comes from the full images
        m = _onnx_margin(matcher.config, chain_margin(matcher.config, d_min, d_max), extra_margin)
    if onnx:
        t1 = time.perf_counter()
        disp, lwin, rwin, wta = _onnx_region(matcher, left, right, box, d_min, d_max, m, unary)
        lx0, y0 = lwin[0], lwin[1]
    else:
        # one crop for both views: the region, widened left by the farthest match
        # (no shift of the right crop: shifted disparities would round differently)
        y0, y1 = max(0, box.y - m.vertical), min(H, box.y + box.h + m.vertical)
        lx0 = max(0, box.x - m.left - (d_max - 1))
        lx1 = min(W, max(box.x + box.w + m.right, lx0 + d_max))
        lc = np.ascontiguousarray(left[y0:y1, lx0:lx1])
        rc = np.ascontiguousarray(right[y0:y1, lx0:lx1])
        lwin = rwin = (lx0, y0, lx1 - lx0, y1 - y0)
        t1 = time.perf_counter()
        disp = matcher.compute(lc, rc, d_min, d_max).data
    t2 = time.perf_counter()
    by, bx = box.y - y0, box.x - lx0

    def in_image(region: np.ndarray) -> np.ndarray:  # the box of a region map, NaN around it
        out = np.full((H, W), np.nan, np.float32)
        out[box.y:box.y + box.h, box.x:box.x + box.w] = region[by:by + box.h, bx:bx + box.w]
        return out

    out, un = in_image(disp), (in_image(wta) if onnx and unary else None)
    t3 = time.perf_counter()
    return RoiResult(Disparity(out), box, d_min, d_max, lwin, rwin,
                     {"crop": t1 - t0, "match": t2 - t1, "total": t3 - t0}, un)


def match_roi_depth(matcher, left: np.ndarray, right: np.ndarray, box, calib: StereoCalibration,
                    z_min: float, z_max: float, extra_margin: int = 0, unary: bool = False) -> RoiResult:
    """:func:`match_roi` over the disparities of depths [z_min, z_max] metres of ``calib``'s rig.

    Raises:
        DepthRangeError: see :func:`disparity_search_range`. BoxError: see :func:`check_box`.
    """
    check_pair_images(left, right)
    check_box(box, left.shape[:2])
    d_min, d_max = disparity_search_range(calib, z_min, z_max, width=left.shape[1])
    return match_roi(matcher, left, right, box, d_min, d_max, extra_margin, unary=unary)
