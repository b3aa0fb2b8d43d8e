"""Training of the brick detector (:class:`~rapnet.perception.bricknet.BrickNet`).

:class:`DetectorTrainConfig` is a frozen dataclass read from YAML
(``rapnet/configs/detector/bricknet-cpu.yaml``); :class:`DetectorTrainer` runs the loop:
crops from :class:`~rapnet.train.detector_data.DetSampler`, CenterNet focal loss on the
centre heatmap, L1 on log size and offset at centre cells, cross-entropy on the colour
segmentation, Adam with a cosine schedule, atomic checkpoints (:mod:`rapnet.train.checkpoint`)
and metrics (:class:`~rapnet.train.logs.MetricsLog`). ``resume=True`` continues from
``<out_dir>/last.pt`` with the generator and torch RNG states, so a resumed run draws
the same crops as an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import torch
import torch.nn.functional as F

from rapnet.config_build import build_dataclass
from rapnet.errors import ConfigError
from rapnet.io.yamlfile import read_yaml_mapping
from rapnet.perception.bricknet import BrickNet, BrickNetConfig
from rapnet.train.checkpoint import latest_checkpoint, load_checkpoint, rng_state, save_checkpoint, set_rng_state
from rapnet.train.detector_data import DetBatch, DetSampler, find_bin_samples, load_bin_sample
from rapnet.train.logs import MetricsLog

__all__ = ["DetectorTrainConfig", "load_detector_config", "focal_loss", "detection_loss", "DetectorTrainer",
           "load_bricknet"]

DEFAULT_CLASSES = ("white", "black", "bright_red", "bright_blue", "bright_yellow", "dark_green", "bright_green",
                   "orange", "reddish_brown", "light_bluish_grey", "dark_bluish_grey", "tan", "medium_azure",
                   "lime", "dark_red", "bright_pink", "medium_lavender", "dark_tan", "sand_blue", "dark_blue")


@dataclass(frozen=True)
class DetectorTrainConfig:
    """One detector training run (lengths in pixels, times in minutes).

    ``data`` lists folders of rendered bins; ``classes`` the colours, in output order
    (default: the renderer's palette); ``crop`` the (height, width) of a training crop.
    """

    data: tuple[str, ...] = ()
    classes: tuple[str, ...] = DEFAULT_CLASSES
    width: int = 24
    crop: tuple[int, int] = (256, 256)
    scale: tuple[float, float] = (0.8, 1.25)
    min_pixels: int = 20
    max_samples: int = 0
    batch_size: int = 8
    steps: int = 3000
    lr: float = 2e-3
    warmup_steps: int = 100
    weight_decay: float = 1e-4
    seg_weight: float = 0.5
    size_weight: float = 1.0
    seed: int = 0
    out_dir: str = "runs/bricknet"
    checkpoint_every: int = 200
    keep_checkpoints: int = 3
    log_every: int = 25
    threads: int = 1
    max_minutes: float = 0.0
    progress: bool = True

    def __post_init__(self) -> None:
        for k in ("width", "batch_size", "steps", "checkpoint_every", "log_every"):
            if int(getattr(self, k)) <= 0:
                raise ConfigError(f"detector config: {k} must be > 0, got {getattr(self, k)!r}")
        if len(self.crop) != 2 or any(int(c) % 16 or int(c) <= 0 for c in self.crop):
            raise ConfigError(f"detector config: crop must be (h, w), positive multiples of 16, got {self.crop!r}")
        if len(self.scale) != 2 or not 0 < self.scale[0] <= self.scale[1]:
            raise ConfigError(f"detector config: scale must be (low, high) with 0 < low <= high, got {self.scale!r}")
        if not self.lr > 0 or self.threads < 0 or self.max_minutes < 0:
            raise ConfigError("detector config: need lr > 0, threads >= 0, max_minutes >= 0")
        BrickNetConfig(tuple(self.classes), int(self.width))  # validates classes / width


def load_detector_config(path: str | Path, **overrides) -> DetectorTrainConfig:
    """Read a config YAML; ``overrides`` (not None) replace its keys."""
    raw = read_yaml_mapping(path, ConfigError, "a detector training config")
    raw.update({k: v for k, v in overrides.items() if v is not None})
    return build_dataclass(DetectorTrainConfig, raw, str(path))


def focal_loss(logits: torch.Tensor, target: torch.Tensor, alpha: float = 2.0, beta: float = 4.0) -> torch.Tensor:
    """CenterNet's penalty-reduced focal loss, summed and divided by the number of centres."""
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target.eq(1.0).float()
    pos_loss = -torch.log(p) * (1 - p) ** alpha * pos
    neg_loss = -torch.log(1 - p) * p ** alpha * (1 - target) ** beta * (1 - pos)
    return (pos_loss.sum() + neg_loss.sum()) / pos.sum().clamp(min=1.0)


def detection_loss(out: dict, b: dict, size_weight: float = 1.0, seg_weight: float = 0.5) -> tuple[torch.Tensor, dict]:
    """Total loss and its parts (floats) for raw outputs ``out`` and batch tensors ``b``."""
    heat = focal_loss(out["heat"], b["heat"])
    m = b["centre"]
    n = m.sum().clamp(min=1.0)
    size = (F.l1_loss(out["size"], b["size"], reduction="none") * m).sum() / n
    off = (F.l1_loss(out["offset"], b["offset"], reduction="none") * m).sum() / n
    seg = F.cross_entropy(out["seg"], b["seg"])
    total = heat + size_weight * size + off + seg_weight * seg
    return total, {k: float(v.detach()) for k, v in (("heat", heat), ("size", size), ("offset", off), ("seg", seg))}


def _tensors(batch: DetBatch) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(v) for k, v in dataclasses.asdict(batch).items()}


def load_bricknet(path: str | Path) -> tuple[BrickNet, dict]:
    """A BrickNet from a training checkpoint (``.pt``), and the checkpoint's info."""
    ck = load_checkpoint(path, "bricknet")
    net = BrickNet(BrickNetConfig.from_dict(ck["preset"]))
    net.load_state_dict(ck["model"])
    return net.eval(), dict(ck.get("info", {}))


class DetectorTrainer:
    """Trains a BrickNet as ``cfg`` says; ``samples`` replaces loading ``cfg.data`` (tests)."""

    def __init__(self, cfg: DetectorTrainConfig, resume: bool = False, samples=None) -> None:
        self.cfg = cfg
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        torch.manual_seed(cfg.seed)
        self.net = BrickNet(BrickNetConfig(tuple(cfg.classes), int(cfg.width)))
        self.opt = torch.optim.AdamW(self.net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        self.gen = np.random.default_rng(cfg.seed)
        self.out = Path(cfg.out_dir)
        if samples is None:
            if not cfg.data:
                raise ConfigError("detector config: data is empty; name folders of rendered bins")
            paths = find_bin_samples(cfg.data)
            paths = paths[: cfg.max_samples] if cfg.max_samples else paths
            from tqdm import tqdm

            samples = [load_bin_sample(p, cfg.classes) for p in tqdm(paths, desc="load", disable=not cfg.progress)]
        self.sampler = DetSampler(samples, len(cfg.classes), tuple(cfg.crop), tuple(cfg.scale),
                                  min_pixels=cfg.min_pixels)
        self.step, self.elapsed = 0, 0.0
        self.log = MetricsLog(self.out, resume=resume)
        if resume:
            self._resume()

    def _resume(self) -> None:
        path = latest_checkpoint(self.out)
        if path is None:
            return
        ck = load_checkpoint(path, "bricknet")
        if ck["preset"] != self.net.cfg.to_dict():
            raise ConfigError(f"{path}: checkpoint is of another network ({ck['preset']}); "
                              f"use another out_dir or the same classes and width")
        self.net.load_state_dict(ck["model"])
        self.opt.load_state_dict(ck["optim"])
        self.step, self.elapsed = int(ck["step"]), float(ck.get("elapsed", 0.0))
        set_rng_state(self.gen, ck["gen"][0])
        torch.set_rng_state(ck["torch_rng"])
        self.log.truncate(self.step)

    def summary(self) -> dict:
        return {"steps": self.step, "train_seconds": round(self.elapsed, 1), "data": list(self.cfg.data),
                "samples": len(self.sampler.samples), "batch_size": self.cfg.batch_size,
                "crop": list(self.cfg.crop), "seed": self.cfg.seed, "torch_threads": torch.get_num_threads()}

    def checkpoint(self) -> Path:
        state = {"model": {k: v.detach().clone() for k, v in self.net.state_dict().items()},
                 "optim": self.opt.state_dict(), "step": self.step, "gen": [rng_state(self.gen)],
                 "torch_rng": torch.get_rng_state(), "preset": self.net.cfg.to_dict(),
                 "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self.cfg).items()},
                 "elapsed": self.elapsed, "info": self.summary()}
        return save_checkpoint(self.out, self.step, state, self.cfg.keep_checkpoints)

    def lr_at(self, step: int) -> float:
        c = self.cfg
        if step < c.warmup_steps:
            return c.lr * (step + 1) / c.warmup_steps
        t = (step - c.warmup_steps) / max(1, c.steps - c.warmup_steps)
        return c.lr * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * min(1.0, t))))

    def train_step(self) -> dict:
        for g in self.opt.param_groups:
            g["lr"] = self.lr_at(self.step)
        b = _tensors(self.sampler.sample(self.gen, self.cfg.batch_size))
        self.net.train()
        out = self.net(b["image"])
        loss, parts = detection_loss(out, b, self.cfg.size_weight, self.cfg.seg_weight)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.net.parameters(), 10.0)
        self.opt.step()
        self.step += 1
        return {"loss": float(loss.detach()), **parts}

    def _log_row(self, acc: list[dict]) -> dict:
        row = {"step": self.step, **{k: float(np.mean([a[k] for a in acc])) for k in acc[0]},
               "lr": self.opt.param_groups[0]["lr"], "time_s": round(self.elapsed, 1)}
        self.log.append(row)
        return row

    def run(self, stop_after: Optional[int] = None) -> dict:
        """Train to ``cfg.steps`` (or ``stop_after`` more steps, or ``max_minutes``); returns the last row."""
        from tqdm import tqdm

        cfg = self.cfg
        end = cfg.steps if stop_after is None else min(cfg.steps, self.step + stop_after)
        bar = tqdm(total=cfg.steps, initial=self.step, unit="step", disable=not cfg.progress, desc="train")
        t_start = t0 = time.time()
        acc, last = [], {}
        try:
            while self.step < end:
                m = self.train_step()
                acc.append(m)
                now = time.time()
                self.elapsed, t0 = self.elapsed + now - t0, now
                bar.update(1)
                bar.set_postfix(loss=f"{m['loss']:.3f}")
                timed_out = cfg.max_minutes and (now - t_start) > cfg.max_minutes * 60
                if self.step % cfg.log_every == 0 or timed_out or self.step == end:
                    last, acc = self._log_row(acc), []
                if self.step % cfg.checkpoint_every == 0 or timed_out:
                    self.checkpoint()
                if timed_out:
                    break
            if self.step % cfg.checkpoint_every:
                self.checkpoint()
        finally:
            bar.close()
        if self.log.rows:
            self.log.plot()
        return {"step": self.step, **last}
