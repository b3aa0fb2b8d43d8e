"""The training loop: data, optimiser, schedule, checkpoints, validation, logging.

:class:`Trainer` is built from a :class:`TrainConfig`. ``resume=True`` restores the last
checkpoint of ``out_dir`` (weights, optimiser, step, the data generator and torch RNG
states), so the resumed run reaches the same weights as an uninterrupted one (tested).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Optional

import numpy as np
import torch

from rapnet.errors import ConfigError, DatasetError, ModelError
from rapnet.nets.luo import LuoNet
from rapnet.nets.weights import load_state_into, load_weights, save_weights
from rapnet.train.checkpoint import latest_checkpoint, load_checkpoint, rng_state, save_checkpoint, set_rng_state
from rapnet.train.config import OptimConfig, TrainConfig, config_to_dict
from rapnet.train.data import CropSampler, Scene, find_scenes, load_scenes, split_scenes
from rapnet.train.ddp import DistInfo, cleanup_distributed, resolve_device, setup_distributed
from rapnet.train.logs import MetricsLog
from rapnet.train.loss import DenseScorer, luo_loss, wta_accuracy
from rapnet.train.validate import ValSample, evaluate_samples, load_val_sets

__all__ = ["lr_at", "build_optimizer", "Trainer", "compact_scene"]


def lr_at(cfg: OptimConfig, step: int, total: int) -> float:
    """Learning rate of ``step`` (0-based) of ``total``: warm-up, then constant/step/cosine."""
    base = cfg.lr
    if cfg.warmup_steps and step < cfg.warmup_steps:
        return base * (step + 1) / cfg.warmup_steps
    if cfg.schedule == "step":
        return base * cfg.gamma ** sum(step >= m for m in cfg.milestones)
    if cfg.schedule == "cosine":
        t = (step - cfg.warmup_steps) / max(1, total - cfg.warmup_steps)
        lo = base * cfg.min_lr_ratio
        return lo + (base - lo) * 0.5 * (1 + math.cos(math.pi * min(1.0, t)))
    return base


def build_optimizer(cfg: OptimConfig, params) -> torch.optim.Optimizer:
    if cfg.name == "adam":
        return torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    if cfg.name == "adamw":
        return torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    return torch.optim.SGD(params, lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay)


def _key(p: Path) -> str:
    """A scene's identity for rescans: its path and when its left image was written."""
    try:
        return f"{p}@{(Path(p) / 'left.png').stat().st_mtime_ns}"
    except OSError:
        return f"{p}@gone"


def compact_scene(s: Scene) -> Scene:
    """Keep a scene in memory as float16 images (halves the footprint; 8-bit sources are exact)."""
    return Scene(s.left.astype(np.float16), s.right.astype(np.float16), s.gt, s.valid, s.name)


class Trainer:
    """Trains a LuoNet as configured.

    Args:
        cfg: the run's configuration.
        resume: continue from ``<out_dir>/last.pt`` (ModelError if it is of another preset).
        train_groups: scenes to train on instead of ``cfg.data.train`` (tests).
        val_samples: validation pairs instead of those named by ``cfg.val``.
    """

    def __init__(self, cfg: TrainConfig, resume: bool = False,
                 train_groups: Optional[list[list[Scene]]] = None,
                 val_samples: Optional[list[ValSample]] = None) -> None:
        self.cfg = cfg
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        self.device = resolve_device(cfg.device)
        self.dist: DistInfo = setup_distributed(self.device)
        if self.dist.enabled and self.device.type == "cuda":
            self.device = resolve_device(cfg.device, self.dist.local_rank)
        self.out = Path(cfg.out_dir)
        torch.manual_seed(cfg.seed)
        self.net = LuoNet(cfg.model.build_preset())
        if cfg.model.init and not resume:
            self._init_from(cfg.model.init)
        self.net = self.net.to(self.device)
        self.scorer = DenseScorer(self.net, cfg.data.max_disp)
        self.model = self.scorer
        if self.dist.enabled and cfg.shortcut.epsilon > 0:
            raise ConfigError("shortcut.epsilon: the shortcut term runs in one process only; "
                              "train it without torchrun or set shortcut.epsilon to 0")
        if self.dist.enabled:
            from torch.nn.parallel import DistributedDataParallel as DDP

            ids = [self.device.index] if self.device.type == "cuda" else None
            self.model = DDP(self.scorer, device_ids=ids)
        self.opt = build_optimizer(cfg.optim, self.net.parameters())
        self.gen = np.random.default_rng([cfg.seed, self.dist.rank])
        self.step = 0
        self.elapsed = 0.0
        self.best: Optional[float] = None
        rendered_val: list[Path] = []
        if train_groups is None:
            train_groups, rendered_val = self._load_data()
        self.sampler = CropSampler(train_groups, cfg.data.weights or None, self.net.receptive_field,
                                   cfg.data.crop_height, cfg.data.crop_width, cfg.data.max_disp,
                                   cfg.data.augment)
        self.val_samples = val_samples
        self._rendered_val = rendered_val[: cfg.val.max_rendered]
        for root in cfg.val.rendered:
            self._rendered_val += find_scenes(root)[: cfg.val.max_rendered]
        self.log = MetricsLog(self.out, resume=resume) if self.dist.is_main else None
        if resume:
            self._resume()

    # -- setup -----------------------------------------------------------------------------
    def _scan(self, root: str, cap: int) -> tuple[list[Path], list[Path]]:
        d = self.cfg.data
        if d.rescan_every and not Path(root).is_dir():
            return [], []
        try:
            paths = find_scenes(root)
        except DatasetError:
            if d.rescan_every:
                return [], []
            raise
        tr, va = split_scenes(paths, d.val_fraction)
        return (tr[:cap] if cap else tr), va

    def _load_data(self) -> tuple[list[list[Scene]], list[Path]]:
        d = self.cfg.data
        if not d.train:
            raise ConfigError("data.train is empty: name at least one folder of rendered scenes")
        groups, val = [], []
        self._loaded: list[dict[str, str]] = []  # per folder: scene path -> _key when loaded
        for root, cap in zip(d.train, d.caps()):
            tr, va = self._scan(root, cap)
            groups.append([compact_scene(s) for s in load_scenes(tr, progress=self.cfg.progress and self.dist.is_main)])
            self._loaded.append({str(p): _key(p) for p in tr})
            val += va
        if not any(groups):
            raise DatasetError(f"no training scenes in {list(d.train)}")
        return groups, val

    def rescan(self) -> int:
        """Load scenes that appeared (or were rewritten) in the train folders since the last
        scan; a rewritten scene replaces its old copy. Returns how many were read.

        A scene still being written (unreadable) is skipped and tried again next time."""
        added = 0
        for i, (root, cap) in enumerate(zip(self.cfg.data.train, self.cfg.data.caps())):
            tr, _ = self._scan(root, cap)
            pos = {s.name: j for j, s in enumerate(self.sampler.groups[i])}
            fresh = []
            for p in tr:
                key = _key(p)
                if self._loaded[i].get(str(p)) == key:
                    continue
                try:
                    scene = compact_scene(load_scenes([p])[0])
                except Exception:  # half-written scene: retry at the next scan
                    continue
                self._loaded[i][str(p)] = key
                if scene.name in pos:
                    self.sampler.groups[i][pos[scene.name]] = scene
                else:
                    fresh.append(scene)
                added += 1
            self.sampler.add_scenes(i, fresh)
        return added

    def _init_from(self, path: str) -> None:
        """Start from the weights in ``path`` (same preset and feature normalisation)."""
        start = load_weights(path, self.net.preset.name)
        if start.preset != self.net.preset:
            raise ModelError(f"model.init {path}: weights are for {start.preset}, the config builds {self.net.preset}")
        self.net.load_state_dict(start.state_dict())

    def _resume(self) -> None:
        path = latest_checkpoint(self.out)
        if path is None:
            return
        ck = load_checkpoint(path, self.net.preset.name)
        load_state_into(self.net, ck["model"], str(path))
        self.opt.load_state_dict(ck["optim"])
        self.step = int(ck["step"])
        self.elapsed = float(ck.get("elapsed", 0.0))
        self.best = ck.get("best")
        gens = ck["gen"]
        if self.dist.rank < len(gens):
            set_rng_state(self.gen, gens[self.dist.rank])
        torch.set_rng_state(ck["torch_rng"])
        if self.log is not None:
            self.log.truncate(self.step)

    def _state(self) -> dict:
        gens = [rng_state(self.gen)]
        if self.dist.enabled:
            import torch.distributed as dist

            gens = [None] * self.dist.world_size
            dist.all_gather_object(gens, rng_state(self.gen))
        return {
            "model": {k: v.detach().cpu() for k, v in self.net.state_dict().items()},
            "optim": self.opt.state_dict(), "step": self.step, "gen": gens,
            "torch_rng": torch.get_rng_state(), "preset": self.net.preset.to_dict(),
            "config": config_to_dict(self.cfg), "elapsed": self.elapsed, "best": self.best,
            "info": self.summary(),
        }

    def summary(self) -> dict:
        return {"steps": self.step, "train_seconds": round(self.elapsed, 1),
                "data": list(self.cfg.data.train), "batch_size": self.cfg.batch_size,
                "crop": [self.cfg.data.crop_height, self.cfg.data.crop_width],
                "max_disp": self.cfg.data.max_disp, "world_size": self.dist.world_size,
                "scenes": dict(zip(self.cfg.data.train, self.sampler.sizes)) if hasattr(self, "sampler") else {},
                "device": str(self.device), "torch_threads": torch.get_num_threads(),
                **({"init": self.cfg.model.init} if self.cfg.model.init else {})}

    # -- one step ----------------------------------------------------------------------------
    def train_step(self) -> dict:
        cfg = self.cfg
        for g in self.opt.param_groups:
            g["lr"] = lr_at(cfg.optim, self.step, cfg.steps)
        b = self.sampler.sample(self.gen, cfg.batch_size)
        left, right = b.left.to(self.device), b.right.to(self.device)
        target, inside = b.target.to(self.device), b.inside.to(self.device)
        self.net.train()
        if cfg.shortcut.epsilon > 0:
            loss, scores, n = self._shortcut_loss(left, right, inside, target)
        else:
            scores = self.model(left, right, inside)
            loss, n = luo_loss(scores, target)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.optim.grad_clip:
            torch.nn.utils.clip_grad_norm_(self.net.parameters(), cfg.optim.grad_clip)
        self.opt.step()
        self.step += 1
        return {"loss": float(loss.detach()), "acc2": wta_accuracy(scores.detach(), target),
                "pixels": n, "lr": self.opt.param_groups[0]["lr"]}

    def _shortcut_loss(self, left, right, inside, target):
        """The loss of the clean crops, plus that of the crops moved along its gradient, plus
        ``shortcut.weight`` times the mean squared difference of their features
        (:class:`~rapnet.train.config.ShortcutConfig`); the clean scores; supervised pixels."""
        sc = self.cfg.shortcut
        left, right = left.detach().requires_grad_(True), right.detach().requires_grad_(True)
        fl, fr = self.net.features_valid(left), self.net.features_valid(right)
        scores = self.scorer.scores(fl, fr, inside)
        loss, n = luo_loss(scores, target)
        gl, gr = torch.autograd.grad(loss, (left, right), retain_graph=True)

        def moved(x, g):
            rms = g.pow(2).mean(dim=(1, 2, 3), keepdim=True).sqrt().clamp_min(1e-12)
            return (x + sc.epsilon * g / rms).detach()

        ml, mr = moved(left, gl), moved(right, gr)
        pl, pr = self.net.features_valid(ml), self.net.features_valid(mr)
        moved_loss, _ = luo_loss(self.scorer.scores(pl, pr, inside), target)
        tie = (pl - fl).pow(2).mean() + (pr - fr).pow(2).mean()
        return loss + moved_loss + sc.weight * tie, scores, n

    # -- validation, checkpoints -------------------------------------------------------------
    def validate(self) -> dict:
        if self.val_samples is None:
            self.val_samples = load_val_sets(self.cfg.val.datasets, self._rendered_val)
        if not self.val_samples:
            return {}
        v = self.cfg.val
        res = evaluate_samples(self.net, self.val_samples, v.output, v.sgm, v.sgm_p1, v.sgm_p2)
        if self.cfg.threads:
            # numba's parallel SGM starts an OpenMP pool that resets torch's thread count
            # (it shares the OpenMP runtime): training would go on with every core
            torch.set_num_threads(self.cfg.threads)
        return res

    def checkpoint(self) -> Optional[Path]:
        state = self._state()  # every rank joins the gather
        if not self.dist.is_main:
            return None
        return save_checkpoint(self.out, self.step, state, self.cfg.keep_checkpoints)

    def _maybe_best(self, res: dict) -> None:
        key = "mean/sgm_bad2" if "mean/sgm_bad2" in res else "mean/wta_bad2"
        if key in res and (self.best is None or res[key] < self.best):
            self.best = res[key]
            save_weights(self.out / "best.safetensors", self.net,
                         {**self.summary(), "selected_by": key, key: res[key]})

    # -- the loop ----------------------------------------------------------------------------
    def run(self, stop_after: Optional[int] = None) -> dict:
        """Train until ``cfg.steps`` (or ``stop_after`` more steps, or ``max_minutes``).

        Returns the last logged metrics with ``step``.
        """
        from tqdm import tqdm

        cfg = self.cfg
        end = cfg.steps if stop_after is None else min(cfg.steps, self.step + stop_after)
        bar = tqdm(total=cfg.steps, initial=self.step, unit="step", dynamic_ncols=True,
                   disable=not (cfg.progress and self.dist.is_main), desc="train")
        t_start, t0, last = time.time(), time.time(), {}
        acc = []
        try:
            while self.step < end:
                if cfg.data.rescan_every and self.step % cfg.data.rescan_every == 0 and self.step \
                        and hasattr(self, "_loaded"):
                    n_new = self.rescan()
                    if n_new and self.log is not None:
                        self.log.append({"step": self.step, "new_scenes": n_new,
                                         "scenes": sum(self.sampler.sizes)})
                m = self.train_step()
                acc.append(m)
                now = time.time()
                self.elapsed += now - t0
                t0 = now
                bar.update(1)
                bar.set_postfix(loss=f"{m['loss']:.3f}", acc2=f"{m['acc2']:.2f}")
                if self.log is not None and cfg.log_every and self.step % cfg.log_every == 0:
                    last = {"step": self.step, "loss": float(np.mean([a["loss"] for a in acc])),
                            "acc2": float(np.nanmean([a["acc2"] for a in acc])), "lr": m["lr"],
                            "time_s": round(self.elapsed, 1)}
                    acc = []
                    self.log.append(last)
                if cfg.val.every and self.step % cfg.val.every == 0 and self.dist.is_main:
                    self._validate_and_log()
                    t0 = time.time()
                timed_out = cfg.max_minutes and (time.time() - t_start) > cfg.max_minutes * 60
                if (cfg.checkpoint_every and self.step % cfg.checkpoint_every == 0) or timed_out:
                    self.checkpoint()
                if timed_out:
                    break
            if self.step % max(cfg.checkpoint_every, 1) != 0 or not cfg.checkpoint_every:
                self.checkpoint()
        finally:
            bar.close()
        if self.dist.is_main:
            save_weights(self.out / "final.safetensors", self.net, self.summary())
            if self.log is not None and self.log.rows:
                self.log.plot()
        return {"step": self.step, **last}

    def _validate_and_log(self) -> None:
        res = self.validate()
        if res:
            row = {"step": self.step, "time_s": round(self.elapsed, 1), **res}
            self.log.append(row)
            self.log.plot()
            self._maybe_best(res)

    def close(self) -> None:
        cleanup_distributed(self.dist)
