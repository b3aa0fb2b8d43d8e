"""The learned cost on onnxruntime: image pair -> features -> :class:`CostVolume`, no torch.

:class:`OnnxLuoCost` is the twin of :class:`rapnet.nets.cost.LuoCost` (same numbers
within float rounding, tested); :func:`default_model` finds the shipped model
``rapnet/weights/<preset>.onnx``.

Beyond same-size pairs it matches *regions* (:meth:`OnnxLuoCost.region_volume`): a left
window against a right window of other width, the ROI path's way of computing features
only where they are needed.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

import numba
import numpy as np

from rapnet.cost.census import _popcount
from rapnet.errors import ModelError, ShapeError, ValueRangeError
from rapnet.io.images import to_gray_float
from rapnet.runtime.correlation import OUTPUTS, correlation_cost, finite_ranges
from rapnet.runtime.session import FeatureModel, open_model
from rapnet.types import CostVolume, check_pair_images

__all__ = ["WEIGHTS_DIR", "default_model", "box_aggregate", "OnnxLuoCost"]

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"


def default_model(preset: str = "luo9n") -> Path:
    """``rapnet/weights/<preset>.onnx``; ModelError saying how to make it when it is missing."""
    p = WEIGHTS_DIR / f"{preset}.onnx"
    if p.is_file():
        return p
    st = WEIGHTS_DIR / f"{preset}.safetensors"
    if st.is_file():
        how = f"export the shipped weights: python export/export_onnx.py --checkpoint {st} --out {p}"
    else:
        how = (f"no weights for {preset!r} are shipped either: train them (rapnet train, see "
               f"rapnet/configs/train/), then python export/export_onnx.py --checkpoint CKPT --out {p}")
    have = sorted(q.name for q in WEIGHTS_DIR.glob("*.onnx")) if WEIGHTS_DIR.is_dir() else []
    raise ModelError(f"no ONNX model for preset {preset!r} at {p} (ONNX models there: {have}); {how}")


@numba.njit(cache=True, parallel=True, fastmath=False)
def _box_mean(cost, k, scale, out):  # pragma: no cover - compiled
    """out = scale * mean of the finite samples of each k x k window, per disparity; +inf kept.

    Rows in parallel; each output row sums its k input rows (values and finite counts)
    into row-local arrays, then k neighbours along x. The window is cut at the border.
    """
    H, W, D = cost.shape
    r = k // 2
    inf = np.float32(np.inf)
    for y in numba.prange(H):
        vs = np.zeros((W, D), np.float32)
        vc = np.zeros((W, D), np.float32)
        for yy in range(max(0, y - r), min(H, y + r + 1)):
            src = cost[yy]
            for x in range(W):
                a, s, c = src[x], vs[x], vc[x]
                for i in range(D):
                    v = a[i]
                    f = v < inf
                    s[i] += v if f else np.float32(0.0)
                    c[i] += np.float32(1.0) if f else np.float32(0.0)
        ts = np.empty(D, np.float32)
        tc = np.empty(D, np.float32)
        for x in range(W):
            ts[:] = 0.0
            tc[:] = 0.0
            for xx in range(max(0, x - r), min(W, x + r + 1)):
                s, c = vs[xx], vc[xx]
                for i in range(D):
                    ts[i] += s[i]
                    tc[i] += c[i]
            centre, o = cost[y, x], out[y, x]
            for i in range(D):
                o[i] = inf if centre[i] == inf else ts[i] / tc[i] * scale


def box_aggregate(cost: np.ndarray, k: int, scale: float = 1.0) -> np.ndarray:
    """Mean of each disparity slice over a k x k window of pixels, (H, W, D) -> (H, W, D).

    The numpy twin of :func:`rapnet.nets.cost.box_aggregate`: +inf samples are left out of
    the means and stay +inf; the window is cut at the image border. One numba pass
    (separable sums of values and finite counts, rows in parallel), times ``scale``:
    faster than OpenCV box filters with separable counts and a separate scaling
    (docs/performance.md).

    Args:
        cost: float32 (H, W, D), +inf outside the image.
        k: odd window side (1: the cost times ``scale``).
        scale: factor applied to the means (the cost scale of the presets).

    Returns:
        float32 (H, W, D), a new array (``cost`` itself when k == 1 and scale == 1).
    """
    cost = np.ascontiguousarray(cost, np.float32)
    if k == 1:
        return cost if scale == 1.0 else cost * np.float32(scale)
    out = np.empty_like(cost)
    _box_mean(cost, int(k), np.float32(scale), out)
    return out


def _volume(cost: np.ndarray, d_min: int) -> CostVolume:
    """A :class:`CostVolume` of a volume :func:`correlation_cost` wrote, without the NaN scan.

    Its kernels write no NaN (finite features give finite scores and costs; +inf only
    where x - d is outside; tested), and the scan is a serial pass over the whole
    volume, a measurable share of the ROI path's time (docs/performance.md).
    """
    cv = CostVolume.__new__(CostVolume)
    cv.cost, cv.d_min = cost, int(d_min)
    return cv


def _census_window(img: np.ndarray, x0: int, x1: int, y0: int, y1: int, r: int) -> np.ndarray:
    """Rows ``y0:y1``, columns ``x0:x1`` of ``img`` with ``r`` pixels of context on every side:
    real pixels inside the image, its edge replicated beyond it, as the full frame's census
    transform pads, so the window's census strings equal the full frame's."""
    H, W = img.shape
    rows = np.clip(np.arange(y0 - r, y1 + r), 0, H - 1)
    cols = np.clip(np.arange(x0 - r, x1 + r), 0, W - 1)
    return np.ascontiguousarray(img[rows][:, cols])


def _add_census(cost: np.ndarray, left: np.ndarray, right: np.ndarray, window: int, weight: float,
                d_min: int, right_x0: int, r: int, crop: bool = False) -> None:
    """cost += weight * census Hamming bits where cost is finite (in place).

    ``left`` and ``right`` are the images (``crop`` False) or, with ``crop``, windows that carry
    ``r`` context pixels on every side (:func:`_census_window`), the right one starting at
    column ``right_x0`` of the left one's frame. A right pixel outside ``right`` is left as it
    is (the learned cost is already +inf there).
    """
    from rapnet.cost.census import census_transform

    cl, cr = census_transform(left, window), census_transform(right, window)
    if crop:
        cl, cr = cl[r:-r or None, r:-r or None], cr[r:-r or None, r:-r or None]
    _census_add_kernel(cost, np.ascontiguousarray(cl), np.ascontiguousarray(cr), int(d_min), int(right_x0),
                       np.float32(weight))


@numba.njit(cache=True, parallel=True)
def _census_add_kernel(cost, cl, cr, d_min, right_x0, weight):  # pragma: no cover - compiled
    H, W, D = cost.shape
    wr, words = cr.shape[1], cr.shape[2]
    for y in numba.prange(H):
        for x in range(W):
            for i in range(D):
                c = cost[y, x, i]
                xr = x - d_min - i - right_x0
                if c == np.inf or xr < 0 or xr >= wr:
                    continue
                s = np.uint64(0)
                for k in range(words):
                    s += _popcount(cl[y, x, k] ^ cr[y, xr, k])
                cost[y, x, i] = c + weight * np.float32(s)


class OnnxLuoCost:
    """An ONNX feature model ready to turn image pairs into cost volumes.

    Args:
        model: a :class:`FeatureModel`, or the path of an ``.onnx`` file (default: the
            shipped model of ``preset``).
        preset: preset of the shipped model, when ``model`` is not given.
        threads: onnxruntime intra-op threads (default: onnxruntime's choice).
        output: ``neg_log_softmax``, ``neg_score`` or ``one_minus_prob``.
        scale: factor applied to the cost, > 0.
        block: correlation block width in columns.
        aggregate: odd side of a box filter averaging the cost per disparity (1 = none),
            as :class:`rapnet.nets.cost.LuoCost`.
        census: odd census window whose Hamming distances (grey, in bits) are added to the
            learned cost (0 = none): the learned + census cost. The learned part is then
            ``scale`` times the network's cost, the census part ``census_weight`` times the bits.
        census_weight: weight of the census bits, >= 0.
    """

    def __init__(self, model: FeatureModel | str | os.PathLike | None = None, preset: str = "luo9n",
                 threads: Optional[int] = None, output: str = "neg_log_softmax", scale: float = 1.0,
                 block: int = 64, aggregate: int = 1, census: int = 0, census_weight: float = 1.0) -> None:
        if isinstance(aggregate, bool) or int(aggregate) != aggregate or aggregate < 1 or aggregate % 2 == 0:
            raise ValueRangeError(f"cost aggregate window must be odd and >= 1, got {aggregate}")
        if isinstance(census, bool) or int(census) != census or census < 0 or (census and census % 2 == 0):
            raise ValueRangeError(f"census window must be 0 (none) or odd and >= 1, got {census}")
        if not census_weight >= 0:
            raise ValueRangeError(f"census_weight must be >= 0, got {census_weight}")
        if output not in OUTPUTS:
            raise ValueRangeError(f"unknown cost output {output!r}; expected one of {', '.join(OUTPUTS)}")
        if not scale > 0:
            raise ValueRangeError(f"cost scale must be > 0, got {scale}")
        if not isinstance(model, FeatureModel):
            model = open_model(model if model is not None else default_model(preset), threads)
        self.model = model
        self.output, self.scale, self.block = output, float(scale), int(block)
        self.aggregate = int(aggregate)
        self.census, self.census_weight = int(census), float(census_weight)

    @property
    def census_cap(self) -> float:
        """The largest cost the census part adds (weight times its bits; 0 without census)."""
        return self.census_weight * (self.census * self.census - 1) if self.census else 0.0

    @property
    def half(self) -> int:
        """Context pixels the features read on each side (receptive_field // 2)."""
        return self.model.half

    def __call__(self, left: np.ndarray, right: np.ndarray, d_min: int, d_max: int,
                 stats: Optional[tuple[float, float, float, float]] = None) -> CostVolume:
        """Cost volume (H, W, d_max - d_min) of a same-size pair.

        Args:
            stats: (mean_l, std_l, mean_r, std_r) normalisation of the two views
                (default: each image's own, as the torch path).
        """
        check_pair_images(left, right)
        d_min, d_max = int(d_min), int(d_max)
        if d_max <= d_min:
            raise ValueRangeError(f"need d_min < d_max (range [d_min, d_max)), got {d_min}, {d_max}")
        sl, sr = (None, None) if stats is None else (tuple(stats[:2]), tuple(stats[2:]))
        fl = self.model.features(left, sl)
        fr = self.model.features(right, sr)
        cost = correlation_cost(fl, fr, d_min, d_max, self.output, self.scale, self.block, aggregate=self.aggregate)
        if self.census:
            _add_census(cost, to_gray_float(left), to_gray_float(right), self.census, self.census_weight, d_min, 0, 0)
        return _volume(cost, d_min)

    def region_volume(self, left: np.ndarray, right: np.ndarray, left_box: tuple[int, int, int, int],
                      right_cols: tuple[int, int], d_min: int, d_max: int,
                      row_max: Optional[np.ndarray] = None) -> CostVolume:
        """Cost volume of a left window against the right columns it can reach.

        Features are computed on the window plus ``half`` pixels of context (clipped to the
        image, zero beyond it as the full frame pads), normalised with the full images'
        statistics, so every cost equals the full-frame cost of the same pixel; with
        ``aggregate > 1`` that holds ``aggregate // 2`` pixels inside the window's edges
        that are not image borders (the box mean is cut at the window).

        Args:
            left, right: the full rectified images (same shape).
            left_box: (x, y, w, h) window of the left image.
            right_cols: [x0, x1) columns of the right image to match against (same rows).
            d_min, d_max: disparity range.
            row_max: float32 (h,) array for each row's largest finite cost (see
                :func:`~rapnet.runtime.correlation.correlation_cost`).

        Returns:
            CostVolume (h, w, d_max - d_min); +inf where ``x - d`` leaves the right image
            or ``right_cols``: the column rule of :meth:`region_ranges`.
        """
        from rapnet.runtime.session import image_stats

        check_pair_images(left, right)
        H, W = left.shape[:2]
        x, y, w, h = (int(v) for v in left_box)
        r0, r1 = max(0, int(right_cols[0])), min(W, int(right_cols[1]))
        if w < 1 or h < 1 or x < 0 or y < 0 or x + w > W or y + h > H or r1 <= r0:
            raise ShapeError(f"region {left_box} / right columns {right_cols} do not fit a {W}x{H} image")
        c = self.model.in_channels
        fl = self._window_features(left, image_stats(left, c), x, x + w, y, y + h)
        fr = self._window_features(right, image_stats(right, c), r0, r1, y, y + h)
        # left-map column u is image column x + u: the right map starts at r0 - x
        cost = correlation_cost(fl, fr, int(d_min), int(d_max), self.output, self.scale, self.block,
                                right_x0=r0 - x, right_limits=(-x, W - x), aggregate=self.aggregate,
                                row_max=row_max)
        if self.census:
            r = self.census // 2
            lg = _census_window(to_gray_float(left), x, x + w, y, y + h, r)
            rg = _census_window(to_gray_float(right), r0, r1, y, y + h, r)
            _add_census(cost, lg, rg, self.census, self.census_weight, int(d_min), r0 - x, r, crop=True)
            if row_max is not None:
                row_max += np.float32(self.census_cap)  # a bound: the int16 SGM's scale only
        return _volume(cost, int(d_min))

    @staticmethod
    def region_ranges(width: int, left_x: int, right_cols: tuple[int, int], image_width: int,
                      d_min: int, d_max: int) -> tuple[np.ndarray, np.ndarray]:
        """Finite index range per column of :meth:`region_volume`'s volume (``finite_ranges``).

        Args:
            width: the window's width; left_x: its first image column.
            right_cols, d_min, d_max: as :meth:`region_volume`; image_width: the image's.
        """
        r0, r1 = max(0, int(right_cols[0])), min(int(image_width), int(right_cols[1]))
        return finite_ranges(int(width), int(d_min), int(d_max), r0 - int(left_x), r1 - r0,
                             (-int(left_x), int(image_width) - int(left_x)))

    def _window_features(self, img: np.ndarray, stats, x0: int, x1: int, y0: int, y1: int) -> np.ndarray:
        """(C, y1 - y0, x1 - x0) features of a window, equal to the full frame's there."""
        from rapnet.runtime.session import normalize_image

        H, W = img.shape[:2]
        k = self.half
        cx0, cx1, cy0, cy1 = max(0, x0 - k), min(W, x1 + k), max(0, y0 - k), min(H, y1 + k)
        x = normalize_image(img[cy0:cy1, cx0:cx1], self.model.in_channels, stats)
        # the window with k pixels of context on every side: real pixels inside the image,
        # the zeros the full frame is padded with beyond it; then the unpadded tower
        pad = ((0, 0), (0, 0), (cy0 - (y0 - k), (y1 + k) - cy1), (cx0 - (x0 - k), (x1 + k) - cx1))
        if any(p for pair in pad for p in pair):
            x = np.pad(x, pad)
        return self.model.run_valid(x)[0]
