"""The siamese patch network of Luo, Schwing & Urtasun (CVPR 2016), in torch.

A *tower* is a stack of unpadded convolutions, each followed by batch norm and ReLU except
the last (which has neither ReLU nor batch norm, so features can be negative). The same
tower (shared weights) runs on the left and the right image; the score of disparity ``d``
at left pixel ``(x, y)`` is the dot product of the left feature at ``(x, y)`` and the right
feature at ``(x - d, y)``.

Two ways to run the same weights, equal to float rounding (tested):

* **patch mode** (:meth:`LuoNet.patch_scores`): a left ``R x R`` patch and a right
  ``R x (R + D - 1)`` strip give ``D`` scores, as in the paper.
* **full-image mode** (:meth:`LuoNet.forward`): the image is zero-padded by ``R // 2`` on
  every side (after the per-image normalisation of :func:`prepare_image`, so zero is the
  image mean), and the tower computes every pixel's feature at once: output ``(B, C, H, W)``.

Presets (:data:`PRESETS`; receptive field ``R = 1 + sum(k - 1)``, plus ``census_input - 1``):

=========  ====================================  ========  ===
name       layers                                channels  R
=========  ====================================  ========  ===
luo9       4 x 3x3                               64        9
luo9n      4 x 3x3                               32        9
luo9s      4 x 3x3                               16        9
luo9c      3x3 soft census, 2 x 1x1 + 2 x 3x3    16        7
luo19      9 x 3x3                               64        19
luo19n     9 x 3x3                               32        19
luo29      5 x 5x5 + 4 x 3x3                     64        29
luo37      9 x 5x5                               64        37
=========  ====================================  ========  ===

``luo19``/``luo29``/``luo37`` follow, to the best of our knowledge, the paper's KITTI
networks (9 layers of 64 filters; the 37-pixel one all 5x5, the 19-pixel one all 3x3; the
exact 5x5/3x3 split of the 29-pixel one is our choice). ``luo9`` is the 9x9 window of the
seed experiments; ``luo9n`` is its narrow twin (about 4x fewer multiply-adds), ``luo9s`` the
slim one (4x fewer again: the robot PC's speed budget), ``luo9c`` the slim tower on a 3x3 soft
census of its input (:class:`SoftCensus`; its first two convolutions 1x1, so its work stays
near ``luo9s``'s and its window at 7 pixels), and ``luo19n``
the narrow twin of ``luo19``: the 19-pixel window at 2.6x the cost of ``luo9n``, trainable on a CPU.

The forward pass holds no data-dependent Python control flow, so it exports to ONNX
with dynamic height and width.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from rapnet.errors import ConfigError, ShapeError

__all__ = ["LuoPreset", "PRESETS", "get_preset", "LocalNorm", "SoftCensus", "DomainNorm", "LuoNet", "prepare_image", "tower_flops"]


@dataclass(frozen=True)
class LuoPreset:
    """Architecture of one tower.

    Attributes:
        name: preset name (stored in checkpoints; a checkpoint only loads into its preset).
        kernels: kernel size of each convolution layer (odd, >= 1).
        channels: feature channels of every layer.
        in_channels: image channels fed to the tower (1 = grey, as in the paper).
        normalize: if True, features are L2-normalised per pixel (cosine similarity)
            and scores are divided by ``temperature``; if False, plain dot products.
        temperature: softmax temperature of normalised features (ignored otherwise).
        local_norm: odd window of a local normalisation of the input before the first
            convolution, ``(x - local mean) / sqrt(local variance + eps^2)`` (0 = none): the
            features then ignore a local gain and offset between the views, as census and
            ZNCC do. The receptive field grows by ``local_norm - 1``.
        local_eps: ``eps`` of the local normalisation, in units of the globally normalised
            input (its std is 1).
        local_keep: feed the first convolution the globally normalised input beside the
            locally normalised one (two channels per image channel), so the tower can use
            either.
        domain_norm: normalise the hidden layers as DSMNet does (:class:`DomainNorm`: instance
            normalisation without affine, then each pixel's feature vector to unit length, then
            a learned scale and bias per channel) in place of batch normalisation, whose running
            statistics carry the training domain. The statistics are the input's own: a crop's
            in training, the whole image (or ROI) at inference.
        census_input: odd window of a soft census transform of the input before the first
            convolution (:class:`SoftCensus`; 0 = none): each of the window's ``k*k - 1``
            neighbours becomes a channel, ``clip((x(neighbour) - x(centre)) / census_sigma, -1, 1)``.
            Like census it ignores an offset between the views and gives texture a few grey
            levels deep full weight. The receptive field grows by ``census_input - 1``.
        census_sigma: the softness of that transform, in units of the globally normalised input
            (its std is 1: at a grey std of 50 levels, 0.05 is 2.5 grey levels).
    """

    name: str
    kernels: tuple[int, ...]
    channels: int
    in_channels: int = 1
    normalize: bool = False
    temperature: float = 0.05
    local_norm: int = 0
    local_eps: float = 0.1
    local_keep: bool = False
    domain_norm: bool = False
    census_input: int = 0
    census_sigma: float = 0.05

    def __post_init__(self) -> None:
        if not self.kernels or any(int(k) < 1 or int(k) % 2 == 0 for k in self.kernels):
            raise ConfigError(f"preset {self.name!r}: kernels must be odd and >= 1, got {self.kernels}")
        if self.channels < 1 or self.in_channels < 1:
            raise ConfigError(
                f"preset {self.name!r}: channels and in_channels must be >= 1, "
                f"got {self.channels}, {self.in_channels}"
            )
        if self.temperature <= 0:
            raise ConfigError(f"preset {self.name!r}: temperature must be > 0, got {self.temperature}")
        if int(self.local_norm) < 0 or (self.local_norm and int(self.local_norm) % 2 == 0):
            raise ConfigError(f"preset {self.name!r}: local_norm must be 0 or odd, got {self.local_norm}")
        object.__setattr__(self, "local_norm", int(self.local_norm))
        if not self.local_eps > 0:
            raise ConfigError(f"preset {self.name!r}: local_eps must be > 0, got {self.local_eps}")
        if int(self.census_input) < 0 or (self.census_input and int(self.census_input) % 2 == 0) \
                or int(self.census_input) == 1:
            raise ConfigError(f"preset {self.name!r}: census_input must be 0 or an odd window >= 3, "
                              f"got {self.census_input}")
        object.__setattr__(self, "census_input", int(self.census_input))
        if self.census_input and self.local_norm:
            raise ConfigError(f"preset {self.name!r}: census_input and local_norm both transform the input; "
                              "choose one")
        if not self.census_sigma > 0:
            raise ConfigError(f"preset {self.name!r}: census_sigma must be > 0, got {self.census_sigma}")
        object.__setattr__(self, "kernels", tuple(int(k) for k in self.kernels))

    @property
    def receptive_field(self) -> int:
        """Side of the square window one feature sees, pixels."""
        return 1 + sum(k - 1 for k in self.kernels) + max(0, self.local_norm - 1) + max(0, self.census_input - 1)

    @property
    def first_channels(self) -> int:
        """Channels into the first convolution: the image's, twice with ``local_keep``, one per
        neighbour of the window with ``census_input``."""
        if self.census_input:
            return self.in_channels * (self.census_input ** 2 - 1)
        return self.in_channels * (2 if self.local_norm and self.local_keep else 1)

    @property
    def half(self) -> int:
        """Padding of the full-image mode: ``receptive_field // 2``."""
        return self.receptive_field // 2

    def to_dict(self) -> dict:
        d = asdict(self)
        d["kernels"] = list(self.kernels)
        return d


PRESETS: dict[str, LuoPreset] = {
    "luo9": LuoPreset("luo9", (3, 3, 3, 3), 64),
    "luo9n": LuoPreset("luo9n", (3, 3, 3, 3), 32),
    "luo9s": LuoPreset("luo9s", (3, 3, 3, 3), 16),
    "luo9c": LuoPreset("luo9c", (1, 1, 3, 3), 16, census_input=3, census_sigma=0.02),
    "luo19": LuoPreset("luo19", (3,) * 9, 64),
    "luo19n": LuoPreset("luo19n", (3,) * 9, 32),
    "luo29": LuoPreset("luo29", (5,) * 5 + (3,) * 4, 64),
    "luo37": LuoPreset("luo37", (5,) * 9, 64),
}


def get_preset(name: str, **overrides) -> LuoPreset:
    """The preset called ``name``, optionally with fields replaced (e.g. ``normalize=True``)."""
    if name not in PRESETS:
        raise ConfigError(f"unknown network preset {name!r}; known: {', '.join(sorted(PRESETS))}")
    if not overrides:
        return PRESETS[name]
    fields = PRESETS[name].to_dict()
    unknown = set(overrides) - set(fields)
    if unknown:
        raise ConfigError(f"unknown preset fields {sorted(unknown)}; known: {sorted(fields)}")
    fields.update(overrides)
    return LuoPreset(**fields)


def tower_flops(preset: LuoPreset, height: int, width: int) -> float:
    """Floating-point operations (2 per multiply-add) of the full-image tower on one image, the
    soft census of ``census_input`` counted as the dense convolution it exports as."""
    total, cin = 0.0, preset.first_channels
    if preset.census_input:
        total += 2.0 * preset.census_input ** 2 * preset.first_channels * height * width
    for k in preset.kernels:
        total += 2.0 * k * k * cin * preset.channels * height * width
        cin = preset.channels
    return total


class LocalNorm(nn.Module):
    """Unpadded local normalisation of a ``k x k`` window: (B, C, H, W) -> (B, C, H - k + 1, W - k + 1).

    ``(x - mean) / sqrt(var + eps^2)`` over each window, the centre pixel's value; ``eps`` is
    in the units of the globally normalised input (unit std), so flat, noisy regions are not
    blown up to unit contrast.
    """

    def __init__(self, k: int, eps: float = 0.1, keep: bool = False) -> None:
        super().__init__()
        self.k, self.eps, self.keep = int(k), float(eps), bool(keep)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        r = self.k // 2
        mean = F.avg_pool2d(x, self.k, stride=1)
        var = (F.avg_pool2d(x * x, self.k, stride=1) - mean * mean).clamp_min(0.0)
        centre = x[:, :, r:x.shape[2] - r, r:x.shape[3] - r]
        local = (centre - mean) / torch.sqrt(var + self.eps ** 2)
        return torch.cat([centre, local], dim=1) if self.keep else local


class SoftCensus(nn.Module):
    """Unpadded soft census transform of a ``k x k`` window: (B, C, H, W) -> (B, C * (k*k - 1),
    H - k + 1, W - k + 1), channel ``c * (k*k - 1) + j`` holding
    ``clip((x[c](p + o_j) - x[c](p)) / sigma, -1, 1)`` for the window's j-th neighbour ``o_j``
    (row-major, the centre left out). Census keeps only the sign of each difference; this keeps
    its size below ``sigma`` too, so the tower can still tell a faint step from noise. A fixed
    convolution and a clip: it exports to ONNX as ``Conv`` and ``Clip``, and holds no weights
    (the kernel is derived from ``k``, not stored in checkpoints).

    >>> t = SoftCensus(3, 0.1)(torch.tensor([[[[0.0, 0.0, 0.0], [0.0, 0.05, 1.0], [0.0, 0.0, 0.0]]]]))
    >>> [round(float(v), 2) for v in t.flatten()]
    [-0.5, -0.5, -0.5, -0.5, 1.0, -0.5, -0.5, -0.5]
    """

    def __init__(self, k: int, sigma: float, channels: int = 1) -> None:
        super().__init__()
        self.k, self.sigma, self.channels = int(k), float(sigma), int(channels)
        n = self.k * self.k
        kernel = torch.zeros(n - 1, 1, self.k, self.k)
        centre = n // 2
        for j, o in enumerate(i for i in range(n) if i != centre):
            kernel[j, 0, o // self.k, o % self.k] = 1.0
            kernel[j, 0, centre // self.k, centre % self.k] = -1.0
        self.register_buffer("kernel", kernel.repeat(self.channels, 1, 1, 1) / self.sigma, persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.clamp(F.conv2d(x, self.kernel, groups=self.channels), -1.0, 1.0)


class DomainNorm(nn.Module):
    """DSMNet's domain normalisation of (B, C, H, W) features: each channel to zero mean and unit
    variance over the image (instance normalisation, no affine), each pixel's C-vector to unit
    length, then ``weight * x + bias`` per channel. Both steps discard statistics that belong to
    one domain (the image's contrast, the features' overall scale); nothing is kept between
    batches, so train and eval modes compute the same.

    >>> out = DomainNorm(4)(torch.randn(2, 4, 5, 6) * 7 + 3)
    >>> bool(torch.allclose(out.norm(dim=1), torch.ones(2, 5, 6), atol=1e-4))
    True
    """

    def __init__(self, channels: int, eps: float = 1e-5) -> None:
        super().__init__()
        self.eps = float(eps)
        self.weight = nn.Parameter(torch.ones(channels))
        self.bias = nn.Parameter(torch.zeros(channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.instance_norm(x, eps=self.eps)
        x = x / torch.sqrt((x * x).sum(dim=1, keepdim=True) + self.eps)
        return x * self.weight[None, :, None, None] + self.bias[None, :, None, None]


class LuoNet(nn.Module):
    """One shared tower and the two ways to score disparities with it.

    Args:
        preset: a :class:`LuoPreset` or a preset name.

    >>> net = LuoNet("luo9n").eval()
    >>> net(torch.zeros(1, 1, 12, 20)).shape
    torch.Size([1, 32, 12, 20])
    """

    def __init__(self, preset: LuoPreset | str) -> None:
        super().__init__()
        self.preset = get_preset(preset) if isinstance(preset, str) else preset
        pr = self.preset
        layers: list[nn.Module] = [LocalNorm(pr.local_norm, pr.local_eps, pr.local_keep)] if pr.local_norm else []
        if pr.census_input:
            layers.append(SoftCensus(pr.census_input, pr.census_sigma, pr.in_channels))
        cin = pr.first_channels
        n = len(self.preset.kernels)
        for i, k in enumerate(self.preset.kernels):
            last = i == n - 1
            layers.append(nn.Conv2d(cin, self.preset.channels, k, padding=0, bias=last))
            if not last:
                layers.append(DomainNorm(self.preset.channels) if pr.domain_norm else nn.BatchNorm2d(self.preset.channels))
                layers.append(nn.ReLU(inplace=True))
            cin = self.preset.channels
        self.tower = nn.Sequential(*layers)

    @property
    def receptive_field(self) -> int:
        return self.preset.receptive_field

    def _check(self, x: torch.Tensor, name: str) -> None:
        r = self.preset.receptive_field
        if x.dim() != 4 or x.shape[1] != self.preset.in_channels:
            raise ShapeError(
                f"{name}: expected (B, {self.preset.in_channels}, H, W), got {tuple(x.shape)}"
            )
        if x.shape[2] < r or x.shape[3] < r:
            raise ShapeError(f"{name}: needs at least {r}x{r} pixels (receptive field), got {tuple(x.shape)}")

    def features_valid(self, x: torch.Tensor) -> torch.Tensor:
        """Tower without padding: (B, Cin, H, W) -> (B, C, H - R + 1, W - R + 1)."""
        f = self.tower(x)
        if self.preset.normalize:
            f = F.normalize(f, dim=1) / (self.preset.temperature ** 0.5)
        return f

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Full-image mode: (B, Cin, H, W) normalised image -> (B, C, H, W) features."""
        h = self.preset.half
        return self.features_valid(F.pad(x, (h, h, h, h)))

    def patch_scores(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        """Patch mode: scores of D disparities for each left patch.

        Args:
            left: (B, Cin, R, R) left patches centred on the pixels to match.
            right: (B, Cin, R, R + D - 1) right strips; strip column ``j`` (its window
                centre ``j + R // 2``) corresponds to disparity ``d = D - 1 - j``, i.e. the
                strip's last window is d = 0 (the same x as the left patch).

        Returns:
            (B, D) dot-product scores, index i = disparity i (higher = more similar).
        """
        r = self.preset.receptive_field
        self._check(left, "left patch")
        self._check(right, "right strip")
        if left.shape[2] != r or left.shape[3] != r or right.shape[2] != r:
            raise ShapeError(
                f"patch mode needs left (B, C, {r}, {r}) and right (B, C, {r}, {r}+D-1), "
                f"got {tuple(left.shape)} and {tuple(right.shape)}"
            )
        fl = self.features_valid(left)[:, :, 0, 0]  # (B, C)
        fr = self.features_valid(right)[:, :, 0, :]  # (B, C, D)
        scores = torch.einsum("bc,bcj->bj", fl, fr)
        return torch.flip(scores, dims=[1])


def prepare_image(img: np.ndarray, in_channels: int = 1) -> torch.Tensor:
    """Numpy image (H, W) or (H, W, 3) BGR, uint8 or float -> (1, Cin, H, W) float32 tensor,
    grey (or BGR when ``in_channels == 3``), normalised to zero mean and unit std per image
    (as in the paper). The numbers come from :func:`rapnet.runtime.session.normalize_image`,
    so the torch and ONNX paths feed the tower the same input."""
    from rapnet.runtime.session import normalize_image

    return torch.from_numpy(normalize_image(img, in_channels))
