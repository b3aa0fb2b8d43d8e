"""The optimiser and refinement steps of a configured chain, run on a cost volume.

:meth:`rapnet.stereo.StereoMatcher.optimise` is the public way in; this module holds
the two forms it runs:

* :func:`volume_chain`: a volume of a whole frame, as
  :meth:`~rapnet.stereo.StereoMatcher.compute` runs it after the cost;
* :func:`region_chain`: a volume of a region of a wider frame (the ``luo-onnx`` ROI path
  of :mod:`rapnet.roi`). Its LR check also sees the right pixels left of the region that
  its pixels match, ``border_fill`` works in image columns, and SGM chains take the
  fused sweeps + winners pass when :func:`rapnet.fused.sgm_winners_applies`.
"""

from __future__ import annotations

import dataclasses
import time

import numba
import numpy as np

from rapnet.errors import ConfigError
from rapnet.fused import sgm_winners_applies
from rapnet.io.images import to_gray_float
from rapnet.optim import (border_fill, fill_holes, graphcut, index_to_disparity, lr_check, lr_consistency,
                          median_filter, sgm, subpixel, uniqueness, winners, wta_index)
from rapnet.optim.sgm import sgm_winners
from rapnet.types import CostVolume

__all__ = ["refine_step", "volume_chain", "region_chain", "VOLUME_STEPS"]

VOLUME_STEPS = ("subpixel", "lr_check", "uniqueness")
"""The refinement steps that read the cost volume (the others rewrite the map)."""


def refine_step(step, disp: np.ndarray, cv: CostVolume | None, idx, right_idx, band: int = 0) -> np.ndarray:
    """One configured refinement step on a disparity map (float32 (H, W), NaN invalid).

    ``cv``, ``idx`` (left WTA indices) and ``right_idx`` are read by the volume steps
    only; ``band`` is ``border_fill``'s (the left columns ``x < band``, i.e. ``d_max``).
    """
    name = step.name
    if name == "subpixel":
        valid = np.isfinite(disp)
        out = subpixel(cv, idx, step.method)
        out[~valid] = np.nan
        return out
    if name == "lr_check":
        return lr_check(disp, cv, step.max_diff, right_idx)
    if name == "uniqueness":
        return uniqueness(disp, cv, idx, step.ratio)
    if name == "median":
        return median_filter(disp, step.size)
    if name == "fill_holes":
        return fill_holes(disp, step.method)
    if name == "border_fill":
        return border_fill(disp, band, step.tolerance)
    raise ConfigError(f"unknown refinement step {name!r}")  # unreachable: validated in config


def _guide(opt, left: np.ndarray) -> np.ndarray | None:
    """The grey guide of adaptive P2 (None for constant P2)."""
    return to_gray_float(left) if opt.p2_gamma > 0 else None


def volume_chain(config, cv: CostVolume, left: np.ndarray, d_max: int) -> tuple[np.ndarray, float]:
    """The config's optimiser and refinement on a whole frame's volume.

    Args:
        config: a :class:`rapnet.stereo_config.StereoConfig`.
        cv: its cost volume (H, W, D).
        left: the left image (H, W[, C]) the volume belongs to (the SGM guide).
        d_max: one past the largest disparity (``border_fill``'s band).

    Returns:
        (float32 (H, W) disparities, NaN invalid; ``time.perf_counter()`` when the
        optimiser was done, for the matcher's timings).
    """
    opt = config.optimise
    if opt.name == "graphcut":
        disp = graphcut(cv, lam=opt.lam, smoothness=opt.smoothness, tau=opt.tau, cycles=opt.cycles).data
        idx = right_idx = None
    else:
        if opt.name == "sgm":
            cv = sgm(cv, opt.p1, opt.p2, opt.paths, opt.p2_gamma, _guide(opt, left), opt.backend)
        if any(s.name == "lr_check" for s in config.refine):
            idx, right_idx = winners(cv)
        else:
            idx, right_idx = wta_index(cv), None
        disp = index_to_disparity(idx, cv.d_min)
    t_opt = time.perf_counter()
    for step in config.refine:
        disp = refine_step(step, disp, cv, idx, right_idx, d_max)
    return disp, t_opt


def region_chain(config, fast: bool, cv: CostVolume, left: np.ndarray, d_max: int, x0: int,
                 cap: float | None = None, ranges: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """The config's optimiser and refinement on the volume of a region whose first column is image column ``x0``.

    Args:
        config, cv, left, d_max: as :func:`volume_chain` (``left`` is the region's).
        fast: take the fused SGM + winners pass when :func:`rapnet.fused.sgm_winners_applies`.
        x0: image column of the volume's first column, >= 0.
        cap, ranges: the volume's largest finite cost and finite index ranges when known
            (see :func:`rapnet.optim.sgm.sgm_winners`); read by the fused pass only.

    Returns:
        float32 (H, W) disparities of the region, NaN invalid.
    """
    if sgm_winners_applies(config, fast):
        return _sgm_chain(config, cv, _guide(config.optimise, left), d_max, x0, cap, ranges)
    return _general_chain(config, cv, left, d_max, x0)


def _sgm_chain(config, cv, guide, d_max: int, x0: int = 0, cap: float | None = None,
               ranges: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """SGM + winners + subpixel (+ LR check) fused (:func:`rapnet.optim.sgm.sgm_winners`), then the map steps.

    Equal to the general chain on the volume (same winners, subpixel to 1e-5 px) when
    :func:`rapnet.fused.sgm_winners_applies`, without the aggregated float volume.
    """
    opt, steps = config.optimise, config.refine
    sub = steps[0].method if steps and steps[0].name == "subpixel" else None
    lr = next((s for s in steps if s.name == "lr_check"), None)
    right_lo = -min(d_max - 1, x0)  # right pixels left of the region that its pixels match
    disp, right = sgm_winners(cv, opt.p1, opt.p2, opt.paths, opt.p2_gamma, guide, sub, lr is not None,
                              right_lo, cap, ranges)
    if lr is not None:
        disp = _lr_wide(disp, right, cv.d_min, right_lo, lr.max_diff)
    return _map_steps([s for s in steps if s.name not in VOLUME_STEPS], disp, d_max, x0)


def _general_chain(config, cv, left: np.ndarray, d_max: int, x0: int) -> np.ndarray:
    """The optimiser and volume steps of :func:`volume_chain`, the LR check and map steps for a region.

    The LR check compares with the right view over the region's columns and the right
    pixels left of it that its pixels match (:func:`_right_wta_wide`), on the volume the
    optimiser left (the region volume for WTA, its SGM sums for SGM).
    """
    from rapnet.stereo_config import WTAConfig

    opt = config.optimise
    lr = next((s for s in config.refine if s.name == "lr_check"), None)
    replace = {"refine": [s for s in config.refine if s.name in VOLUME_STEPS and s is not lr]}
    if lr is not None and opt.name == "sgm":  # the volume the LR check reads: SGM's sums
        cv = sgm(cv, opt.p1, opt.p2, opt.paths, opt.p2_gamma, _guide(opt, left), opt.backend)
        replace["optimise"] = WTAConfig()
    disp, _ = volume_chain(dataclasses.replace(config, **replace), cv, left, d_max)
    disp = disp.astype(np.float32, copy=False)
    if lr is not None:
        right_lo = -min(d_max - 1, x0)
        disp = _lr_wide(disp, _right_wta_wide(cv.cost, cv.d_min, right_lo), cv.d_min, right_lo, lr.max_diff)
    return _map_steps([s for s in config.refine if s.name not in VOLUME_STEPS], disp, d_max, x0)


def _lr_wide(disp: np.ndarray, right: np.ndarray, d_min: int, right_lo: int, max_diff: float) -> np.ndarray:
    """:func:`rapnet.optim.lr_consistency` against right indices of columns [right_lo, W)."""
    if right_lo == 0:
        return lr_consistency(disp, index_to_disparity(right, d_min), max_diff)
    wide = np.full(right.shape, np.nan, np.float32)  # column j: region column j + right_lo
    wide[:, -right_lo:] = disp
    return np.ascontiguousarray(lr_consistency(wide, index_to_disparity(right, d_min), max_diff)[:, -right_lo:])


@numba.njit(cache=True, parallel=True)
def _right_wta_wide(cost, d_min, right_lo):  # pragma: no cover - compiled
    """Right-view WTA indices (H, W - right_lo) of a float volume over columns [right_lo, W).

    As :func:`rapnet.optim.winners`' right view (C_R(x_r, d) = C_L(x_r + d, d), ties to
    the smallest disparity, -1 where every candidate is +inf), for right pixels left of
    the volume's first column too.
    """
    H, W, D = cost.shape
    out = np.full((H, W - right_lo), -1, np.int32)
    for y in numba.prange(H):
        for xr in range(right_lo, W):
            m = np.float32(np.inf)
            bi = -1
            for i in range(max(0, -d_min - xr), min(D, W - d_min - xr)):
                v = cost[y, xr + d_min + i, i]
                if v < m:
                    m = v
                    bi = i
            out[y, xr - right_lo] = bi
    return out


def _map_steps(steps, disp: np.ndarray, d_max: int, x0: int) -> np.ndarray:
    """The refinement steps that rewrite the map, on a region whose first column is image column ``x0``.

    ``border_fill`` works in image columns (its band is the image's left ``d_max``
    columns, and it tests ``x - d < 0``): the region is placed at ``x0`` for it.
    """
    for step in steps:
        if step.name == "border_fill" and x0 > 0:
            wide = np.full((disp.shape[0], x0 + disp.shape[1]), np.nan, np.float32)
            wide[:, x0:] = disp
            disp = np.ascontiguousarray(border_fill(wide, d_max, step.tolerance)[:, x0:])
        else:
            disp = refine_step(step, disp, None, None, None, d_max)
    return disp
