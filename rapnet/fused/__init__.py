"""Fused paths of the stereo chain, and the one place that decides when a chain takes them.

A fused path does in one pass what the general chain (cost volume -> optimiser ->
refinement, :class:`rapnet.stereo.StereoMatcher`) does in several, without the float
volumes in between:

* **census + SGM** (:func:`census_sgm_winners`, :mod:`rapnet.fused.census_sgm`): census
  costs, SGM paths, winners, subpixel fit and LR check row by row, from the two images.
  :meth:`StereoMatcher.compute <rapnet.stereo.StereoMatcher.compute>` takes it when
  :func:`census_sgm_applies`. Its one difference from the general chain: samples outside
  the image count as the largest *possible* census cost instead of the largest one seen.
* **SGM + winners on a volume** (:func:`rapnet.optim.sgm.sgm_winners`): the sweeps,
  winners, subpixel fit and the right view of any volume, without the aggregated float
  volume. :meth:`StereoMatcher.optimise <rapnet.stereo.StereoMatcher.optimise>` takes it
  on a region volume (the ``luo-onnx`` ROI path of :mod:`rapnet.roi`) when
  :func:`sgm_winners_applies`: the same winners as the general chain, subpixel offsets
  within 1e-5 px.

Both need a matcher built with ``fast=True`` (the default).
"""

from __future__ import annotations

from rapnet.fused.census_sgm import THREE_PATH_OVERLAP, census_codes, census_sgm_winners

__all__ = ["census_sgm_applies", "sgm_winners_applies", "census_sgm_winners", "census_codes",
           "THREE_PATH_OVERLAP"]


def census_sgm_applies(config, fast: bool = True) -> bool:
    """Whether :func:`census_sgm_winners` reproduces the config's chain from the images.

    The built-in ``census`` cost without aggregation, SGM on the numba backend and no
    uniqueness test (the fused winners keep no second-best cost).

    Args:
        config: a :class:`rapnet.stereo_config.StereoConfig`.
        fast: the matcher's ``fast`` flag; False never takes a fused path.
    """
    from rapnet.cost import get_cost
    from rapnet.cost.census import census
    from rapnet.cost.window import parse_window

    cost, opt = config.cost, config.optimise
    return (
        bool(fast) and cost.name == "census" and get_cost("census") is census
        and parse_window(cost.params.get("aggregate", 1)) == (1, 1)
        and opt.name == "sgm" and opt.backend == "numba"
        and all(s.name != "uniqueness" for s in config.refine)
    )


def sgm_winners_applies(config, fast: bool = True) -> bool:
    """Whether :func:`rapnet.optim.sgm.sgm_winners` reproduces the config's chain on a volume.

    SGM on the numba backend, then an optional subpixel fit as the first step and no
    uniqueness test (the config already keeps the steps that read the volume before
    those that rewrite the map).

    Args:
        config: a :class:`rapnet.stereo_config.StereoConfig`.
        fast: the matcher's ``fast`` flag; False never takes a fused path.
    """
    opt, steps = config.optimise, [s.name for s in config.refine]
    return bool(fast) and opt.name == "sgm" and opt.backend == "numba" and "uniqueness" not in steps \
        and "subpixel" not in steps[1:]
