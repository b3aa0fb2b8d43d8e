"""Matching costs: a registry of ``fn(left, right, d_min, d_max, **params) -> CostVolume``.

Built in: ``sad``, ``ssd``, ``zsad``, ``lssad``, ``ncc`` (window costs of the RAP course)
and ``census`` (census/Hamming). Another module adds its own with
``register_cost("luo", fn)``; :func:`compute_cost` checks inputs and output for any.
"""

from rapnet.cost.census import census, census_transform, hamming_volume
from rapnet.cost.classical import lssad, ncc, sad, ssd, zsad
from rapnet.cost.registry import (
    CostFunction,
    check_disparity_range,
    compute_cost,
    cost_parameters,
    get_cost,
    list_costs,
    register_cost,
)

for _name, _fn in (("sad", sad), ("ssd", ssd), ("zsad", zsad), ("lssad", lssad), ("ncc", ncc), ("census", census)):
    register_cost(_name, _fn, overwrite=True)

# the learned cost (rapnet.nets): its entry imports torch only when called
from rapnet.nets.learned import luo_cost as _luo_cost  # noqa: E402

register_cost("luo", _luo_cost, overwrite=True)

# the learned cost on onnxruntime (rapnet.runtime): never imports torch
from rapnet.runtime.learned import luo_onnx_cost as _luo_onnx_cost  # noqa: E402

register_cost("luo-onnx", _luo_onnx_cost, overwrite=True)

__all__ = [
    "CostFunction", "register_cost", "get_cost", "list_costs", "compute_cost", "cost_parameters",
    "check_disparity_range",
    "sad", "ssd", "zsad", "lssad", "ncc", "census", "census_transform", "hamming_volume",
]
