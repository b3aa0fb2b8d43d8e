"""The registry entry of the learned cost, importable without torch.

``luo_cost`` has the signature of every cost of :mod:`rapnet.cost`:
``fn(left, right, d_min, d_max, **params) -> CostVolume`` over ``[d_min, d_max)``. torch is
imported only when it is called, so registering it keeps ``import rapnet.cost`` light.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

__all__ = ["luo_cost", "DEFAULT_PRESET"]

DEFAULT_PRESET = "luo9n"


def luo_cost(left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, *,
             weights: Optional[str] = None, preset: str = DEFAULT_PRESET,
             output: str = "neg_log_softmax", scale: float = 1.0, device: Optional[str] = None,
             threads: Optional[int] = None, block: int = 64, aggregate: int = 1):
    """Learned cost volume of a rectified pair.

    Args:
        left, right: images (H, W) or (H, W, 3), uint8 or float.
        d_min, d_max: disparity range [d_min, d_max), integer pixels.
        weights: a ``.safetensors`` or training ``.pt`` file; default the shipped
            weights of ``preset`` (``rapnet/weights/<preset>.safetensors``).
        preset: preset of the shipped weights used when ``weights`` is not given.
        output: ``neg_log_softmax`` (default), ``neg_score`` or ``one_minus_prob``.
        scale: multiplies the cost (to calibrate SGM penalties), > 0.
        device: torch device; default CUDA when present, else CPU.
        threads: torch CPU threads (default: leave torch's setting).
        block: correlation block width in columns.
        aggregate: odd box-filter side averaging the cost per disparity (1 = none).

    Returns:
        CostVolume (H, W, d_max - d_min), float32, lower is better, +inf outside the image.
    """
    import torch

    from rapnet.nets.cost import LuoCost, get_model

    if threads:
        torch.set_num_threads(int(threads))
    device = device or ("cuda" if torch.cuda.is_available() else "cpu")
    net = get_model(weights, preset, device)
    return LuoCost(net, output, scale, block, aggregate)(left, right, d_min, d_max)
