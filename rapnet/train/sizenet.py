"""Training of the size model (:mod:`rapnet.perception.size_model`) on our renders.

Samples are the targets that the pipeline itself locates on rendered bin scenes
(:func:`scene_samples`): each target's :func:`~rapnet.perception.size_model.size_input` and
:func:`~rapnet.perception.size_model.size_scalars`, labelled with the size of the brick whose
instance covers most of its mask (at least half), or "none" (a distractor, the tray, a mix).
So the network learns from the masks and measurements it will be shown, fragments and
mixed masks included. :func:`write_seed_samples` renders (or reuses) the scenes of one seed as
the localisation bench does and writes its samples as one ``.npz``, atomically; a run that
stops resumes at the first seed without a file.

:func:`train_sizenet` fits :class:`SizeNet` (cross-entropy with label smoothing, flips and
brightness changes, AdamW with one cosine cycle), with a checkpoint per epoch and ``resume``;
:func:`export_sizenet` writes the ONNX file that the pipeline loads.

The network, its training and its export serve any model of a located target's window: a
:class:`Head` names its inputs, classes and validation figures (:data:`SIZE_HEAD`, the default;
the colour model's is :func:`rapnet.train.colournet.colour_head`).
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from rapnet.errors import ConfigError
from rapnet.io.atomic import atomic_path
from rapnet.perception.size_model import (CROP_PX, N_CHANNELS, N_SCALARS, NONE, PX_PER_MM, SIZE_CLASSES,
                                          target_inputs)
from rapnet.train.checkpoint import latest_checkpoint, load_checkpoint, save_checkpoint

__all__ = ["CLASSES", "Head", "SIZE_HEAD", "SizeNet", "brick_under", "scene_samples", "write_seed_samples", "load_samples", "train_sizenet",
           "export_sizenet"]

CLASSES = SIZE_CLASSES + (NONE,)
#: A target is labelled with a brick's size when that brick covers at least this share of its mask.
LABEL_SHARE = 0.5


@dataclass(frozen=True)
class Head:
    """What one crop network is trained to tell: the checkpoint's name, its classes, its image
    channels and scalars, whether training scales the image's brightness (the size model's input
    has the light's level removed; the colour model's keeps it), the validation figures
    (``accuracy(probabilities, samples) -> dict``) and how one located scene becomes samples
    (``samples(locator, scene) -> dict``, :func:`write_seed_samples`)."""

    name: str
    classes: tuple
    channels: int
    scalars: int
    brightness: bool
    accuracy: Callable[[np.ndarray, dict], dict]
    samples: Callable[[object, object], dict]


def _size_accuracy(p: np.ndarray, data: dict) -> dict:
    y, rule = data["label"], data["rule"]
    brick = y < len(SIZE_CLASSES)
    sizes = p[:, :len(SIZE_CLASSES)].argmax(1)
    return {"size_accuracy": float(np.mean(sizes[brick] == y[brick])) if brick.any() else float("nan"),
            "rule_accuracy": float(np.mean(rule[brick] == y[brick])) if brick.any() else float("nan"),
            "none_recall": float(np.mean(p[~brick].argmax(1) == len(SIZE_CLASSES))) if (~brick).any() else float("nan")}


def brick_under(truths: dict, masks: np.ndarray, mask: np.ndarray):
    """The brick (of ``truths``, id -> :class:`~rapnet.perception.truth.BrickTruth`) whose
    instance in ``masks`` covers at least :data:`LABEL_SHARE` of a target's ``mask``; None where
    none does (a distractor, the tray, a mix)."""
    from rapnet.perception.truth import object_under

    k, n = object_under(masks, mask)
    b = truths.get(k)
    return b if b is not None and n / max(1, int(mask.sum())) >= LABEL_SHARE else None


def scene_samples(locator, scene) -> dict:
    """The located targets of one rendered scene as samples: ``image`` (N, C, S, S) float16,
    ``scalars`` (N, K) float32, ``label`` (N,) int64 (index into :data:`CLASSES`), ``rule``
    (N,) the footprint rule's size index (-1 for none)."""
    from rapnet.perception.geometry import Rig
    from rapnet.perception.truth import brick_truths

    disp, _ = locator.detection_disparity(scene.left, scene.right)
    res = locator.locate(scene.left, scene.right, disp)
    truths = {b.id: b for b in brick_truths(scene)}
    rig = Rig.from_calibration(locator.calib)
    images, scalars, labels, rule = [], [], [], []
    for t in res.targets:
        x = target_inputs(t, scene.left, res.floor, rig)
        if x is None:
            continue
        b = brick_under(truths, scene.masks, t.detection.mask)
        labels.append(CLASSES.index(b.size) if b is not None and b.size in CLASSES else CLASSES.index(NONE))
        images.append(x[0].astype(np.float16))
        scalars.append(x[1])
        rule.append(SIZE_CLASSES.index(t.detection.size) if t.detection.size in SIZE_CLASSES else -1)
    return {"image": np.asarray(images, np.float16).reshape(-1, N_CHANNELS, CROP_PX, CROP_PX),
            "scalars": np.asarray(scalars, np.float32).reshape(-1, N_SCALARS),
            "label": np.asarray(labels, np.int64), "rule": np.asarray(rule, np.int64)}


#: The size model (:mod:`rapnet.perception.size_model`).
SIZE_HEAD = Head("sizenet", CLASSES, N_CHANNELS, N_SCALARS, True, _size_accuracy, scene_samples)


class SizeNet(nn.Module):
    """Five 3x3 conv + batch norm + ReLU blocks, four 2x2 max-pools (64 -> 4 px), the mean and
    the maximum of the last map beside the scalars, then a hidden layer of 64 and the logits.
    ``head`` (default: the size model's) gives its inputs and outputs."""

    def __init__(self, width: int = 24, head: Head = SIZE_HEAD):
        super().__init__()

        def block(i, o):
            return nn.Sequential(nn.Conv2d(i, o, 3, padding=1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True))

        w = int(width)
        self.features = nn.Sequential(block(head.channels, w), nn.MaxPool2d(2), block(w, w), nn.MaxPool2d(2),
                                      block(w, 2 * w), nn.MaxPool2d(2), block(2 * w, 4 * w), nn.MaxPool2d(2),
                                      block(4 * w, 4 * w))
        self.head = nn.Sequential(nn.Linear(8 * w + head.scalars, 64), nn.ReLU(inplace=True), nn.Dropout(0.2),
                                  nn.Linear(64, len(head.classes)))
        self.width = w

    def forward(self, image: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        y = self.features(image)
        return self.head(torch.cat([y.mean((2, 3)), y.amax((2, 3)), scalars], 1))


def write_seed_samples(out_dir, seed: int, method: str = "luo-onnx-roi", count: int = 12,
                       cache_root: Optional[Path] = None, head: Optional[Head] = None) -> Path:
    """Samples of the ``count`` bin_robot renders of ``seed`` (rendered as the localisation bench
    renders them, reused when cached) as ``out_dir/<seed>.npz``; an existing file is kept. The
    targets are located by the shipped perception config without its size and colour models,
    and ``head``'s ``samples`` (default :data:`SIZE_HEAD`'s, :func:`scene_samples`; the colour
    model's: :func:`rapnet.train.colournet.colour_head`) makes each scene's samples."""
    from rapnet.bench.localisation import cache_dir, render_cache
    from rapnet.io import load_calibration
    from rapnet.perception.config import load_perception_config
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.perception.truth import load_rendered_scene

    out = Path(out_dir) / f"{seed}.npz"
    if out.is_file():
        return out
    cache = cache_dir(seed, cache_root)
    dirs = render_cache(cache, count, seed)
    # the rule and the classifier alone, as the models are asked before they change anything
    config = dataclasses.replace(load_perception_config(), size_model=None, colour_model=None)
    locator = BrickLocator(config, load_calibration(cache / "rig.yaml"), method)
    parts = [(head or SIZE_HEAD).samples(locator, load_rendered_scene(d)) for d in dirs]
    with atomic_path(out) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **{k: np.concatenate([p[k] for p in parts]) for k in parts[0]})
    return out


def load_samples(paths) -> dict:
    """The samples of several :func:`write_seed_samples` files, concatenated (either model's)."""
    parts = []
    for p in paths:
        with np.load(p) as z:
            parts.append({k: z[k] for k in ("image", "scalars", "label", "rule")})
    if not parts:
        raise ConfigError("no crop-model samples given")
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _accuracy(net: SizeNet, data: dict, head: Head, batch: int = 256) -> dict:
    net.eval()
    probs = []
    with torch.no_grad():
        for i in range(0, len(data["label"]), batch):
            x = torch.from_numpy(data["image"][i:i + batch].astype(np.float32))
            probs.append(torch.softmax(net(x, torch.from_numpy(data["scalars"][i:i + batch])), 1).numpy())
    return head.accuracy(np.concatenate(probs) if probs else np.zeros((0, len(head.classes))), data)


def train_sizenet(train: dict, val: Optional[dict], out_dir, epochs: int = 15, batch_size: int = 64,
                  lr: float = 2e-3, width: int = 24, seed: int = 0, threads: int = 1, resume: bool = False,
                  max_minutes: float = 0.0, progress: bool = True, head: Head = SIZE_HEAD) -> SizeNet:
    """Fit a :class:`SizeNet` for ``head`` (default: the size model); a checkpoint (``last.pt``) and a line of ``metrics.jsonl`` per epoch.
    With ``resume``, continue after the last checkpoint's epoch, as the uninterrupted run would
    (the shuffles are per epoch and seed, the dropout's generator is in the checkpoint).
    ``max_minutes`` > 0 stops after the epoch that passes that wall time (resume to go on)."""
    from tqdm import tqdm

    torch.set_num_threads(int(threads))
    n = len(train["label"])
    if n < batch_size:
        raise ConfigError(f"{head.name}: {n} training samples, fewer than a batch of {batch_size}")
    torch.manual_seed(seed)
    net = SizeNet(width, head)
    opt = torch.optim.AdamW(net.parameters(), lr, weight_decay=1e-4)
    per_epoch = n // batch_size
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, lr, total_steps=epochs * per_epoch)
    out = Path(out_dir)
    start = 0
    last = latest_checkpoint(out) if resume else None
    if last is not None:
        st = load_checkpoint(last, head.name)
        net.load_state_dict(st["model"])
        opt.load_state_dict(st["optimizer"])
        sched.load_state_dict(st["scheduler"])
        start = int(st["epoch"])
        torch.set_rng_state(st["torch_rng"])
    began = time.time()
    images, scalars, labels = torch.from_numpy(train["image"]), torch.from_numpy(train["scalars"]), torch.from_numpy(train["label"])
    for epoch in range(start, epochs):
        net.train()
        g = torch.Generator().manual_seed(seed * 1000 + epoch)
        perm = torch.randperm(n, generator=g)
        t0, total = time.time(), 0.0
        for i in tqdm(range(per_epoch), desc=f"{head.name} epoch {epoch + 1}/{epochs}", disable=not progress, leave=False):
            idx = perm[i * batch_size:(i + 1) * batch_size]
            x = images[idx].float()
            flip = torch.rand(len(idx), generator=g) < 0.5
            x[flip] = x[flip].flip(3)
            flip = torch.rand(len(idx), generator=g) < 0.5
            x[flip] = x[flip].flip(2)
            if head.brightness:
                x[:, :3] *= 0.8 + 0.4 * torch.rand(len(idx), 1, 1, 1, generator=g)
            loss = F.cross_entropy(net(x, scalars[idx]), labels[idx], label_smoothing=0.05)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item()
        row = {"epoch": epoch + 1, "loss": total / per_epoch, "seconds": time.time() - t0}
        if val is not None:
            row.update(_accuracy(net, val, head))
        save_checkpoint(out, epoch + 1, {"model": net.state_dict(), "optimizer": opt.state_dict(),
                                         "scheduler": sched.state_dict(), "epoch": epoch + 1, "step": (epoch + 1) * per_epoch,
                                         "preset": {"name": head.name, "width": net.width},
                                         "torch_rng": torch.get_rng_state()})
        with open(out / "metrics.jsonl", "a") as f:
            f.write(json.dumps(row) + "\n")
        if progress:
            print(" ".join(f"{k} {v:.4f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()), flush=True)
        if max_minutes > 0 and time.time() - began > 60 * max_minutes and epoch + 1 < epochs:
            break
    net.eval()
    return net


def export_sizenet(net: SizeNet, path, head: Head = SIZE_HEAD) -> Path:
    """Write ``net`` (trained for ``head``) as ONNX (inputs ``image``, ``scalars``; output
    ``logits``) with its classes and input geometry in the metadata that
    :class:`~rapnet.perception.size_model.CropModel` checks."""
    import onnx

    net.eval()
    path = Path(path)
    with atomic_path(path) as tmp:
        torch.onnx.export(net, (torch.zeros(1, head.channels, CROP_PX, CROP_PX), torch.zeros(1, head.scalars)), str(tmp),
                          input_names=["image", "scalars"], output_names=["logits"],
                          dynamic_axes={"image": {0: "n"}, "scalars": {0: "n"}, "logits": {0: "n"}},
                          opset_version=17, dynamo=False)
        m = onnx.load(str(tmp))
        for k, v in {"classes": json.dumps(list(head.classes)), "crop_px": str(CROP_PX), "px_per_mm": str(PX_PER_MM),
                     "width": str(net.width)}.items():
            p = m.metadata_props.add()
            p.key, p.value = k, v
        onnx.save(m, str(tmp))
    return path
