"""BrickNet: a tiny CenterNet-style brick detector and colour segmenter (torch).

A fully convolutional encoder-decoder that sees an RGB image (values in [0, 1]; height
and width multiples of :data:`STRIDE_IN`) and predicts, at 1/4 resolution (``OUT_STRIDE``):

* ``heat`` (B, C, H/4, W/4): logits of a brick-centre heatmap per colour class,
* ``size`` (B, 2, H/4, W/4): log of the box width and height in output cells,
* ``offset`` (B, 2, H/4, W/4): sub-cell offset of the centre, in cells,
* ``seg`` (B, C + 1, H/4, W/4): per-pixel logits of background (channel 0) or a colour.

:class:`BrickNetExport` wraps it for ONNX so the exported graph speaks the generic
contract of :mod:`rapnet.perception.onnx_detector`: peaks of the heatmap (3x3 max-pool)
-> the ``k`` best -> ``detections`` (1, k, 4 + C) rows of (cx, cy, w, h) in input pixels
and C class scores, plus ``semantic`` (1, C + 1, H/4, W/4) class probabilities.

Classes are brick colours only: the brick's size follows from its metric footprint,
which localisation measures with the disparity.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from rapnet.errors import ConfigError

__all__ = ["OUT_STRIDE", "STRIDE_IN", "BrickNetConfig", "BrickNet", "BrickNetExport", "decode_peaks"]

OUT_STRIDE = 4      # output cells per input pixel
STRIDE_IN = 16      # input height and width must be multiples of this (two pools below 1/4)


@dataclass(frozen=True)
class BrickNetConfig:
    """Architecture of a BrickNet.

    Attributes:
        classes: colour names, in output-channel order.
        width: channels at 1/4 resolution (2x at 1/8 and 1/16).
    """

    classes: tuple[str, ...]
    width: int = 24
    name: str = "bricknet"

    def __post_init__(self) -> None:
        if not self.classes or len(set(self.classes)) != len(self.classes):
            raise ConfigError(f"bricknet classes must be distinct names, got {self.classes!r}")
        if not 4 <= int(self.width) <= 256:
            raise ConfigError(f"bricknet width must be in [4, 256], got {self.width}")

    def to_dict(self) -> dict:
        return {**asdict(self), "classes": list(self.classes)}

    @classmethod
    def from_dict(cls, d: dict) -> "BrickNetConfig":
        return cls(classes=tuple(d["classes"]), width=int(d["width"]), name=str(d.get("name", "bricknet")))


def _conv(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


def _head(cin: int, cout: int, bias: float = 0.0) -> nn.Sequential:
    last = nn.Conv2d(cin, cout, 1)
    nn.init.constant_(last.bias, bias)
    return nn.Sequential(nn.Conv2d(cin, cin, 3, 1, 1), nn.ReLU(inplace=True), last)


class BrickNet(nn.Module):
    """The network; ``forward`` returns the dict of raw head outputs described above."""

    def __init__(self, cfg: BrickNetConfig) -> None:
        super().__init__()
        self.cfg = cfg
        c, n = int(cfg.width), len(cfg.classes)
        self.stem = nn.Sequential(_conv(3, 16, 2), _conv(16, c, 2), _conv(c, c))            # 1/4
        self.down8 = nn.Sequential(_conv(c, 2 * c, 2), _conv(2 * c, 2 * c))                  # 1/8
        self.down16 = nn.Sequential(_conv(2 * c, 2 * c, 2), _conv(2 * c, 2 * c))              # 1/16
        self.up8 = _conv(4 * c, 2 * c)
        self.up4 = _conv(3 * c, c)
        self.heat = _head(c, n, bias=-2.19)   # sigmoid(-2.19) = 0.1: CenterNet's prior
        self.size = _head(c, 2)
        self.offset = _head(c, 2)
        self.seg = _head(c, n + 1)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """(B, 3, H, W) RGB in [0, 1] -> raw outputs at (H/4, W/4)."""
        x = (x - 0.45) / 0.25
        f4 = self.stem(x)
        f8 = self.down8(f4)
        f16 = self.down16(f8)
        u8 = self.up8(torch.cat([f8, F.interpolate(f16, scale_factor=2.0, mode="nearest")], 1))
        u4 = self.up4(torch.cat([f4, F.interpolate(u8, scale_factor=2.0, mode="nearest")], 1))
        return {"heat": self.heat(u4), "size": self.size(u4), "offset": self.offset(u4), "seg": self.seg(u4)}


def decode_peaks(heat_logits: torch.Tensor, size: torch.Tensor, offset: torch.Tensor, k: int) -> torch.Tensor:
    """The ``k`` strongest heatmap peaks as rows (cx, cy, w, h, score_1..score_C).

    Args:
        heat_logits: (1, C, h, w) centre logits.
        size: (1, 2, h, w) log box size in cells.
        offset: (1, 2, h, w) centre offset in cells.
        k: rows to return (``k <= h * w``).

    Returns:
        (1, k, 4 + C) float32; boxes in input pixels (``OUT_STRIDE`` per cell), class
        scores are the sigmoid heat of every class at the peak. A peak is a cell whose best
        class score is the maximum of its 3x3 neighbourhood.
    """
    heat = torch.sigmoid(heat_logits)
    best = heat.max(dim=1, keepdim=True).values                       # (1, 1, h, w)
    peak = (F.max_pool2d(best, 3, 1, 1) == best).to(best.dtype)
    w = heat.shape[3]
    score, idx = torch.topk((best * peak).flatten(1), k, dim=1)        # (1, k)
    ys = torch.div(idx, w, rounding_mode="floor").to(heat.dtype)
    xs = (idx % w).to(heat.dtype)
    cls = torch.gather(heat.flatten(2), 2, idx[:, None, :].expand(-1, heat.shape[1], -1))   # (1, C, k)
    sz = torch.gather(size.flatten(2), 2, idx[:, None, :].expand(-1, 2, -1)).exp()
    off = torch.gather(offset.flatten(2), 2, idx[:, None, :].expand(-1, 2, -1))
    s = float(OUT_STRIDE)
    cx = (xs + off[:, 0] + 0.5) * s
    cy = (ys + off[:, 1] + 0.5) * s
    boxes = torch.stack([cx, cy, sz[:, 0] * s, sz[:, 1] * s], dim=2)   # (1, k, 4)
    return torch.cat([boxes, cls.transpose(1, 2)], dim=2)


class BrickNetExport(nn.Module):
    """A :class:`BrickNet` with the decoding the ONNX contract expects (see module doc)."""

    def __init__(self, net: BrickNet, k: int = 100) -> None:
        super().__init__()
        self.net, self.k = net, int(k)

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.net(image)
        det = decode_peaks(out["heat"], out["size"], out["offset"], self.k)
        return det, torch.softmax(out["seg"], dim=1)
