"""Matching costs: a registry of ``fn(left, right, d_min, d_max, **params) -> CostVolume``.

Built in: ``sad``, ``ssd``, ``zsad``, ``lssad``, ``ncc`` (window costs of the RAP course)
and ``census`` (census/Hamming); the learned ``luo`` (torch) and ``luo-onnx``
(onnxruntime) are registered by name and imported on first use. Another module adds its
own with ``register_cost("name", fn)``; :func:`compute_cost` checks inputs and output for any.
"""

from rapnet.cost.census import census, census_transform, hamming_volume
from rapnet.cost.classical import lssad, ncc, sad, ssd, zsad
from rapnet.cost.registry import (
    CostFunction,
    check_disparity_range,
    call_cost,
    compute_cost,
    cost_parameters,
    get_cost,
    list_costs,
    register_cost,
)

for _name, _fn in (("sad", sad), ("ssd", ssd), ("zsad", zsad), ("lssad", lssad), ("ncc", ncc), ("census", census)):
    register_cost(_name, _fn, overwrite=True)

# the learned costs, by the place of their entry: registering them imports nothing, so
# ``import rapnet.cost`` loads neither the networks nor onnxruntime (nor torch)
register_cost("luo", "rapnet.nets.learned:luo_cost", overwrite=True)  # torch, when called
register_cost("luo-onnx", "rapnet.runtime.learned:luo_onnx_cost", overwrite=True)  # onnxruntime, never torch

__all__ = [
    "CostFunction", "register_cost", "get_cost", "list_costs", "compute_cost", "call_cost", "cost_parameters",
    "check_disparity_range",
    "sad", "ssd", "zsad", "lssad", "ncc", "census", "census_transform", "hamming_volume",
]
