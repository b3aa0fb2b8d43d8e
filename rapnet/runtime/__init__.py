"""Inference of the learned matcher on onnxruntime's CPU provider, without torch.

* :class:`FeatureModel` (:mod:`.session`): an exported feature tower, threads configurable.
* :func:`correlation_cost` (:mod:`.correlation`): features -> cost volume by blocked
  matrix products over rows (numpy) and a fused numba pass.
* :class:`OnnxLuoCost` (:mod:`.cost`): image pair -> :class:`~rapnet.types.CostVolume`.
* :func:`luo_onnx_cost` (:mod:`.learned`): the cost registry's ``luo-onnx`` entry.

Nothing here imports torch (tested with torch blocked). Names load lazily, so
``import rapnet.runtime`` costs nothing until one is used.

Importing it sets ``OMP_WAIT_POLICY=PASSIVE`` unless the environment says otherwise:
numba's OpenMP threads otherwise spin after each parallel kernel, taking the cores
from the two SGM sweep threads and the onnxruntime pool that run next. Measured on
the ROI path (``luo-onnx-roi``, 224x376 box, 64 disparities, machine loaded by two
other jobs): SGM + winners 66 ms of CPU with spinning, 31 ms without; the whole
path 256 -> 203 ms. It acts only if set before numba starts its OpenMP pool (the first
parallel kernel of the process).
"""

from __future__ import annotations

import importlib
import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

_WHERE = {
    "FeatureModel": "session", "open_model": "session", "normalize_image": "session",
    "image_stats": "session", "correlation_cost": "correlation", "OUTPUTS": "correlation",
    "OnnxLuoCost": "cost", "default_model": "cost", "luo_onnx_cost": "learned",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"rapnet.runtime.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'rapnet.runtime' has no attribute {name!r}")
