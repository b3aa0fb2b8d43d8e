"""Inference of the learned matcher on onnxruntime's CPU provider, without torch.

* :class:`FeatureModel` (:mod:`.session`): an exported feature tower, threads configurable.
* :func:`correlation_cost` (:mod:`.correlation`): features -> cost volume in one fused
  numba pass (the default), or by blocked matrix products over rows (numpy/BLAS).
* :class:`OnnxLuoCost` (:mod:`.cost`): image pair -> :class:`~rapnet.types.CostVolume`.
* :func:`luo_onnx_cost` (:mod:`.learned`): the cost registry's ``luo-onnx`` entry.

Nothing here imports torch (tested with torch blocked). Names load lazily, so
``import rapnet.runtime`` costs nothing until one is used, and it changes nothing in the
process: the tuning the ONNX path wants (:func:`~rapnet.runtime.session.tune_process`:
passive OpenMP waiting, glibc keeping freed arrays for reuse) is applied when the first
feature model opens its onnxruntime session.
"""

from __future__ import annotations

import importlib

_WHERE = {
    "FeatureModel": "session", "open_model": "session", "normalize_image": "session",
    "image_stats": "session", "tune_process": "session", "MALLOC_TUNED": "session",
    "correlation_cost": "correlation", "OUTPUTS": "correlation",
    "OnnxLuoCost": "cost", "default_model": "cost", "luo_onnx_cost": "learned",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"rapnet.runtime.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'rapnet.runtime' has no attribute {name!r}")
