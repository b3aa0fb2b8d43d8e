"""The learned matching cost: network features -> correlation -> :class:`CostVolume`.

:class:`LuoCost` holds a network; the registry entry ``luo`` (:func:`rapnet.nets.learned.luo_cost`)
builds one from a weights file, cached per file and device.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

import numpy as np
import torch

from rapnet.errors import ValueRangeError
from rapnet.nets.correlation import correlate, scores_to_cost
from rapnet.nets.luo import LuoNet, prepare_image
from rapnet.nets.weights import load_weights, shipped_weights
from rapnet.types import CostVolume, check_pair_images

__all__ = ["LuoCost", "get_model", "box_aggregate"]

_CACHE: dict[tuple[str, str], LuoNet] = {}


def get_model(weights: Optional[str | os.PathLike] = None, preset: str = "luo9n",
              device: str = "cpu") -> LuoNet:
    """The network of ``weights`` (default: the shipped weights of ``preset``), cached."""
    path = Path(weights) if weights else shipped_weights(preset)
    key = (str(path.resolve()), device)
    if key not in _CACHE:
        _CACHE[key] = load_weights(path).to(device).eval()
    return _CACHE[key]


def box_aggregate(cost: torch.Tensor, k: int) -> torch.Tensor:
    """Mean of each disparity slice over a k x k window of pixels; (H, W, D) -> (H, W, D).

    +inf samples (outside the image) are left out of the means and stay +inf; the window is
    cut at the image border (a mean over the pixels that exist).
    """
    inf = torch.isinf(cost)
    vals = torch.where(inf, torch.zeros_like(cost), cost).permute(2, 0, 1)[None]  # (1, D, H, W)
    cnt = (~inf).to(cost.dtype).permute(2, 0, 1)[None]
    pool = lambda t: torch.nn.functional.avg_pool2d(t, k, stride=1, padding=k // 2,  # noqa: E731
                                                    count_include_pad=False)
    mean = pool(vals) / pool(cnt).clamp_min(1e-12)
    out = mean[0].permute(1, 2, 0).contiguous()
    return out.masked_fill(inf, float("inf"))


class LuoCost:
    """A network ready to turn image pairs into cost volumes.

    Args:
        net: a :class:`LuoNet` (put in eval mode here).
        output: how scores become costs (see :func:`rapnet.nets.correlation.scores_to_cost`).
        scale: factor applied to the cost (to calibrate SGM penalties); must be > 0.
        block: correlation block width in columns.
        aggregate: side of a square box filter averaging the cost over neighbouring pixels
            per disparity (1 = none; odd). Samples outside the image stay +inf.
    """

    def __init__(self, net: LuoNet, output: str = "neg_log_softmax", scale: float = 1.0,
                 block: int = 64, aggregate: int = 1) -> None:
        if scale <= 0:
            raise ValueRangeError(f"cost scale must be > 0, got {scale}")
        if aggregate < 1 or aggregate % 2 == 0:
            raise ValueRangeError(f"cost aggregate window must be odd and >= 1, got {aggregate}")
        self.net = net.eval()
        self.output, self.scale, self.block = output, float(scale), int(block)
        self.aggregate = int(aggregate)

    @property
    def device(self) -> torch.device:
        return next(self.net.parameters()).device

    @torch.no_grad()
    def features(self, img: np.ndarray) -> torch.Tensor:
        """(H, W[, 3]) image -> (1, C, H, W) features (full-image mode)."""
        x = prepare_image(img, self.net.preset.in_channels).to(self.device)
        return self.net(x)

    @torch.no_grad()
    def __call__(self, left: np.ndarray, right: np.ndarray, d_min: int, d_max: int) -> CostVolume:
        check_pair_images(left, right)
        d_min, d_max = int(d_min), int(d_max)
        if d_max <= d_min:
            raise ValueRangeError(f"need d_min < d_max (range [d_min, d_max)), got {d_min}, {d_max}")
        fl, fr = self.features(left), self.features(right)
        scores = correlate(fl, fr, d_min, d_max, self.block)
        cost = scores_to_cost(scores, self.output)[0]
        if self.aggregate > 1:
            cost = box_aggregate(cost, self.aggregate)
        if self.scale != 1.0:
            cost = cost * self.scale
        return CostVolume(cost.cpu().numpy().astype(np.float32), d_min)
