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

It also raises glibc's thresholds for returning freed memory to the system (mmap above
64 MB instead of ~32 MB at most, trimming above 128 MB): the ROI path allocates and
frees a dozen arrays of 10-25 MB per frame, and each came back as fresh pages, 5300 page
faults and 9-11 ms of system time per frame (measured, machine loaded: the whole path
207 -> 197 ms). A process keeps up to 128 MB of freed memory for reuse. Not on other C
libraries; ``RAPNET_MALLOC_TUNING=0`` leaves malloc alone.
"""

from __future__ import annotations

import importlib
import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def _tune_malloc() -> bool:
    """glibc: keep freed blocks up to 64 MB in the heap, trim above 128 MB; False elsewhere."""
    if os.environ.get("RAPNET_MALLOC_TUNING", "1") == "0":
        return False
    import ctypes

    try:
        mallopt = ctypes.CDLL("libc.so.6").mallopt
    except (OSError, AttributeError):  # not glibc
        return False
    M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # malloc.h
    return bool(mallopt(M_MMAP_THRESHOLD, 64 << 20)) and bool(mallopt(M_TRIM_THRESHOLD, 128 << 20))


MALLOC_TUNED = _tune_malloc()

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
