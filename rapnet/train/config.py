"""Training configuration: frozen dataclasses loaded from YAML.

Every section is a frozen dataclass validated in ``__post_init__``; :func:`load_config`
reads a YAML file with ``yaml.safe_load`` and rejects unknown keys with a
:class:`ConfigError` naming the section, the key and the keys it knows.

Example (``rapnet/configs/train/luo9n-cpu.yaml``)::

    model: {preset: luo9n}
    data: {train: [data/render/bin], crop_height: 48, crop_width: 64, max_disp: 96}
    optim: {name: adam, lr: 0.001, schedule: cosine, warmup_steps: 100}
    steps: 4000
    batch_size: 8
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional


from rapnet.config_build import build_dataclass
from rapnet.io.yamlfile import read_yaml_mapping
from rapnet.errors import ConfigError

__all__ = [
    "ModelConfig", "AugmentConfig", "DataConfig", "OptimConfig", "ValConfig", "TrainConfig",
    "load_config", "config_from_dict", "config_to_dict",
]


def _positive(section: str, **values: float) -> None:
    for k, v in values.items():
        if v is None or v <= 0:
            raise ConfigError(f"{section}.{k} must be > 0, got {v!r}")


def _unit(section: str, **values: float) -> None:
    for k, v in values.items():
        if not 0.0 <= v <= 1.0:
            raise ConfigError(f"{section}.{k} must be in [0, 1], got {v!r}")


@dataclass(frozen=True)
class ModelConfig:
    """The network: a preset of :data:`rapnet.nets.luo.PRESETS`, optionally cosine features.

    ``init`` names weights (``.safetensors`` or a ``.pt`` checkpoint) of the same preset to
    start from instead of a random initialisation: fine-tuning, e.g. on renders of your own
    rig. A resumed run ignores it (the checkpoint holds the weights).
    """

    preset: str = "luo9n"
    normalize: bool = False
    temperature: float = 0.05
    local_norm: int = 0  # odd window of the input's local normalisation (0 = the preset's)
    local_eps: float = 0.1  # its floor (units of the globally normalised input)
    local_keep: bool = False  # the global input beside the local one
    domain_norm: bool = False  # DSMNet's domain normalisation in place of batch norm
    census_input: int = 0  # odd window of a soft census of the input before the tower (0 = none)
    census_sigma: float = 0.05  # its softness (units of the globally normalised input)
    kernels: tuple = ()  # the tower's kernel sizes in place of the preset's (e.g. [1, 3, 3, 3])
    init: str = ""

    def __post_init__(self) -> None:
        from rapnet.nets.luo import PRESETS

        if self.preset not in PRESETS:
            raise ConfigError(f"model.preset {self.preset!r} unknown; known: {sorted(PRESETS)}")
        _positive("model", temperature=self.temperature)
        if self.local_norm < 0 or (self.local_norm and self.local_norm % 2 == 0):
            raise ConfigError(f"model.local_norm must be 0 or an odd window, got {self.local_norm}")
        object.__setattr__(self, "kernels", tuple(self.kernels or ()))
        self.build_preset()  # the preset's own checks of census_input, census_sigma and kernels

    def build_preset(self):
        from rapnet.nets.luo import get_preset

        over: dict = {}
        if self.normalize:
            over.update(normalize=True, temperature=self.temperature)
        if self.local_norm:
            over.update(local_norm=self.local_norm, local_eps=self.local_eps, local_keep=self.local_keep)
        if self.domain_norm:
            over.update(domain_norm=True)
        if self.census_input:
            over.update(census_input=self.census_input, census_sigma=self.census_sigma)
        if self.kernels:
            over.update(kernels=tuple(self.kernels))
        return get_preset(self.preset, **over)


@dataclass(frozen=True)
class AugmentConfig:
    """Photometric augmentation, drawn independently for the two views (probabilities and
    ranges; images in [0, 1] before the per-image normalisation)."""

    gain: float = 0.2  # multiplicative gain in [1 - gain, 1 + gain] per view
    bias: float = 0.1  # additive offset in [-bias, bias] per view
    gamma: float = 0.3  # exponent in [1 - gamma, 1 + gamma] per view
    noise: float = 0.02  # std of Gaussian noise, drawn in [0, noise] per view
    blur_prob: float = 0.2  # probability of a Gaussian blur (sigma in [0.3, 1.2]) per view
    vflip_prob: float = 0.5  # probability of flipping both views upside down
    # shortcut removers (0 = off; off draws no random numbers, so older recipes repeat exactly)
    vshift: float = 0.0  # right view moved vertically by a sub-pixel shift in [-vshift, vshift] px
    occlude_prob: float = 0.0  # probability of a flat box (the window's mean) pasted into the right view
    enabled: bool = True

    def __post_init__(self) -> None:
        _unit("augment", gain=self.gain, bias=self.bias, gamma=self.gamma,
              blur_prob=self.blur_prob, vflip_prob=self.vflip_prob, occlude_prob=self.occlude_prob)
        if not 0 <= self.noise <= 0.5:
            raise ConfigError(f"augment.noise must be in [0, 0.5], got {self.noise}")
        if not 0 <= self.vshift <= 4:
            raise ConfigError(f"augment.vshift must be in [0, 4] pixels, got {self.vshift}")


@dataclass(frozen=True)
class DataConfig:
    """Where training pairs come from and how crops are cut.

    Attributes:
        train: folders searched recursively for scenes (``left.png``, ``right.png``,
            ``gt.pfm``); several sets (bin, flying, rooms) are mixed.
        weights: sampling weight of each ``train`` folder (default: equal per folder).
        val_fraction: share of each folder's scenes held out as the rendered validation split.
        crop_height, crop_width: supervised left pixels per crop.
        max_disp: disparities scored per pixel (D); pixels whose true disparity is beyond
            are masked out.
        max_scenes: cap on scenes read per folder (0 = all); a list gives each ``train``
            folder its own cap (a large new set beside the others' usual share).
        rescan_every: every this many steps, look for scenes that appeared in the train
            folders since the start (data still being rendered) and add them; folders
            missing at the start are then allowed. 0 = off (runs repeat exactly).
    """

    train: tuple[str, ...] = ()
    weights: tuple[float, ...] = ()
    val_fraction: float = 0.05
    crop_height: int = 48
    crop_width: int = 64
    max_disp: int = 96
    max_scenes: int | tuple[int, ...] = 0
    rescan_every: int = 0
    augment: AugmentConfig = field(default_factory=AugmentConfig)

    def __post_init__(self) -> None:
        object.__setattr__(self, "train", tuple(str(p) for p in self.train))
        object.__setattr__(self, "weights", tuple(float(w) for w in self.weights))
        if self.weights and len(self.weights) != len(self.train):
            raise ConfigError(
                f"data.weights has {len(self.weights)} values for {len(self.train)} train folders"
            )
        if any(w < 0 for w in self.weights) or (self.weights and sum(self.weights) <= 0):
            raise ConfigError(f"data.weights must be >= 0 with a positive sum, got {self.weights}")
        _positive("data", crop_height=self.crop_height, crop_width=self.crop_width, max_disp=self.max_disp)
        if not 0 <= self.val_fraction < 1:
            raise ConfigError(f"data.val_fraction must be in [0, 1), got {self.val_fraction}")
        if self.rescan_every < 0:
            raise ConfigError(f"data.rescan_every must be >= 0, got {self.rescan_every}")
        if isinstance(self.max_scenes, (list, tuple)):
            object.__setattr__(self, "max_scenes", tuple(int(m) for m in self.max_scenes))
            if len(self.max_scenes) != len(self.train):
                raise ConfigError(f"data.max_scenes has {len(self.max_scenes)} caps for {len(self.train)} train "
                                  f"folders: give one cap, or one per folder")
        if any(m < 0 for m in self.caps()):
            raise ConfigError(f"data.max_scenes must be >= 0, got {self.max_scenes}")

    def caps(self) -> tuple[int, ...]:
        """The cap on scenes read from each ``train`` folder (0 = all)."""
        if isinstance(self.max_scenes, tuple):
            return self.max_scenes
        return (int(self.max_scenes),) * len(self.train)


@dataclass(frozen=True)
class OptimConfig:
    """Optimiser and learning-rate schedule (a pure function of the step)."""

    name: str = "adam"
    lr: float = 1e-3
    weight_decay: float = 0.0
    momentum: float = 0.9
    schedule: str = "cosine"  # constant | step | cosine
    warmup_steps: int = 0
    milestones: tuple[int, ...] = ()
    gamma: float = 0.1
    min_lr_ratio: float = 0.02
    grad_clip: float = 0.0  # 0 = off

    def __post_init__(self) -> None:
        object.__setattr__(self, "milestones", tuple(int(m) for m in self.milestones))
        if self.name not in ("adam", "adamw", "sgd"):
            raise ConfigError(f"optim.name must be adam, adamw or sgd, got {self.name!r}")
        if self.schedule not in ("constant", "step", "cosine"):
            raise ConfigError(f"optim.schedule must be constant, step or cosine, got {self.schedule!r}")
        _positive("optim", lr=self.lr, gamma=self.gamma)
        if self.weight_decay < 0 or self.warmup_steps < 0 or self.grad_clip < 0:
            raise ConfigError("optim.weight_decay, warmup_steps and grad_clip must be >= 0")
        _unit("optim", min_lr_ratio=self.min_lr_ratio, momentum=self.momentum)


@dataclass(frozen=True)
class ValConfig:
    """Validation: bad-2 of WTA (and SGM when available) every ``every`` steps.

    Attributes:
        every: steps between validations (0 = never).
        datasets: real development sets (validation only, never trained on).
        rendered: folders of rendered validation scenes (besides the held-out split).
        max_rendered: rendered validation scenes evaluated per folder (0 = none).
        sgm: also run SGM (the project's ``rapnet.optim`` SGM) when it is importable.
        sgm_p1, sgm_p2: SGM penalties for the learned cost (in cost units).
    """

    every: int = 500
    datasets: tuple[str, ...] = ()
    rendered: tuple[str, ...] = ()
    max_rendered: int = 8
    sgm: bool = True
    sgm_p1: float = 1.0
    sgm_p2: float = 8.0
    output: str = "neg_log_softmax"

    def __post_init__(self) -> None:
        object.__setattr__(self, "datasets", tuple(str(p) for p in self.datasets))
        object.__setattr__(self, "rendered", tuple(str(p) for p in self.rendered))
        if self.every < 0 or self.max_rendered < 0:
            raise ConfigError("val.every and val.max_rendered must be >= 0")
        _positive("val", sgm_p1=self.sgm_p1, sgm_p2=self.sgm_p2)


@dataclass(frozen=True)
class ShortcutConfig:
    """Shortcut avoidance after ITSA (Chuah et al., CVPR 2022): each step also trains on the crops
    moved along the gradient of the loss with respect to them, and ties the tower's features of
    the moved crops to those of the clean ones.

    Attributes:
        epsilon: the step along the gradient, in units of the normalised input: each crop moves
            by ``epsilon`` times its gradient over the gradient's root mean square (0 = off).
        weight: the weight of the feature term, the mean squared difference of the clean and the
            moved crops' features, beside the two losses.
    """

    epsilon: float = 0.0
    weight: float = 1.0

    def __post_init__(self) -> None:
        if self.epsilon < 0 or self.weight < 0:
            raise ConfigError(f"shortcut: epsilon and weight must be >= 0, got {self.epsilon}, {self.weight}")


@dataclass(frozen=True)
class TrainConfig:
    """A whole training run."""

    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    val: ValConfig = field(default_factory=ValConfig)
    shortcut: ShortcutConfig = field(default_factory=ShortcutConfig)
    steps: int = 1000
    batch_size: int = 8
    seed: int = 0
    out_dir: str = "runs/train"
    checkpoint_every: int = 200
    keep_checkpoints: int = 3
    log_every: int = 20
    device: str = "auto"  # auto | cpu | cuda | cuda:N
    threads: int = 0  # torch CPU threads (0 = leave torch's default)
    progress: bool = True
    max_minutes: float = 0.0  # stop (with a checkpoint) after this wall time; 0 = no limit

    def __post_init__(self) -> None:
        _positive("train", steps=self.steps, batch_size=self.batch_size)
        for k in ("checkpoint_every", "keep_checkpoints", "log_every", "threads"):
            if getattr(self, k) < 0:
                raise ConfigError(f"{k} must be >= 0, got {getattr(self, k)}")
        if self.max_minutes < 0:
            raise ConfigError(f"max_minutes must be >= 0, got {self.max_minutes}")
        if not (self.device in ("auto", "cpu", "cuda") or self.device.startswith("cuda:")):
            raise ConfigError(f"device must be auto, cpu, cuda or cuda:N, got {self.device!r}")


_SECTIONS = {"model": ModelConfig, "data": (DataConfig, {"augment": AugmentConfig}), "optim": OptimConfig,
             "val": ValConfig, "shortcut": ShortcutConfig}


def config_from_dict(d: dict) -> TrainConfig:
    """A :class:`TrainConfig` from a plain mapping (ConfigError on unknown keys)."""
    return build_dataclass(TrainConfig, d, "config", _SECTIONS, none_is_empty=True)


def config_to_dict(cfg: TrainConfig) -> dict:
    """Plain (YAML/JSON-able) form of a config; ``config_from_dict`` inverts it."""

    def conv(v):
        if isinstance(v, tuple):
            return [conv(x) for x in v]
        if dataclasses.is_dataclass(v):
            return {f.name: conv(getattr(v, f.name)) for f in dataclasses.fields(v)}
        return v

    return conv(cfg)


def load_config(path: str | os.PathLike, overrides: Optional[dict] = None) -> TrainConfig:
    """Read a training config from YAML; ``overrides`` (nested dict) replaces values."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"training config not found: {p}")
    d = read_yaml_mapping(p, ConfigError, "a training config mapping", empty_ok=True)
    for k, v in (overrides or {}).items():
        if isinstance(v, dict) and isinstance(d.get(k), dict):
            d[k] = {**d[k], **v}
        else:
            d[k] = v
    try:
        return config_from_dict(d)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None
