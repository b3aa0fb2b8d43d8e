"""The cost registry's ``luo-onnx`` entry: the learned cost on onnxruntime, importable light.

``luo_onnx_cost`` has the signature of every cost of :mod:`rapnet.cost`; onnxruntime and
numba load only when it is first called, and torch never.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

__all__ = ["luo_onnx_cost", "DEFAULT_PRESET"]

DEFAULT_PRESET = "luo9n"


def luo_onnx_cost(left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, *,
                  model: Optional[str] = None, preset: str = DEFAULT_PRESET,
                  output: str = "neg_log_softmax", scale: float = 1.0, threads: Optional[int] = None,
                  block: int = 64, aggregate: int = 1, stats: Optional[Sequence[float]] = None,
                  census: int = 0, census_weight: float = 1.0):
    """Learned cost volume of a rectified pair from an exported ONNX feature model.

    Args:
        left, right: images (H, W) or (H, W, 3), uint8 or float.
        d_min, d_max: disparity range [d_min, d_max), integer pixels.
        model: ``.onnx`` file; default the shipped ``rapnet/weights/<preset>.onnx``
            (ModelError saying how to export it when missing).
        preset: preset of the shipped model used when ``model`` is not given.
        output: ``neg_log_softmax`` (default), ``neg_score`` or ``one_minus_prob``.
        scale: multiplies the cost (to calibrate SGM penalties), > 0.
        threads: onnxruntime intra-op threads (default: onnxruntime's choice).
        block: correlation block width in columns.
        aggregate: odd box-filter side averaging the cost per disparity (1 = none), as ``luo``.
        stats: (mean_l, std_l, mean_r, std_r) image normalisation instead of each image's
            own, e.g. the full frame's when the images are crops of it.
        census: odd census window (grey) whose Hamming bits, times ``census_weight``, are
            added to the learned cost (0 = none): the learned + census cost.
        census_weight: weight of the census bits, >= 0.

    Returns:
        CostVolume (H, W, d_max - d_min), float32, lower is better, +inf outside the image.
    """
    from rapnet.runtime.cost import OnnxLuoCost

    cost = OnnxLuoCost(model, preset, threads, output, scale, block, aggregate, census, census_weight)
    return cost(left, right, d_min, d_max, stats=tuple(stats) if stats is not None else None)
