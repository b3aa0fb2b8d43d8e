"""Training checkpoints: everything a resumed run needs to continue bit for bit.

A checkpoint is a ``torch.save`` dict of tensors and plain values only (model, optimiser,
step, the data generator's state as JSON, torch's RNG state, the config, the preset), so
it loads with ``torch.load(weights_only=True)``: no code runs when reading it. Files are
written atomically (temporary file + rename) as ``ckpt_<step>.pt`` with ``last.pt`` beside.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional

import numpy as np
import torch

from rapnet.errors import ModelError
from rapnet.io.atomic import atomic_path

__all__ = ["save_checkpoint", "load_checkpoint", "latest_checkpoint", "rng_state", "set_rng_state"]


def rng_state(gen: np.random.Generator) -> str:
    """The generator's state as JSON (its 128-bit integers survive as JSON numbers)."""
    return json.dumps(gen.bit_generator.state)


def set_rng_state(gen: np.random.Generator, state: str) -> None:
    gen.bit_generator.state = json.loads(state)


def save_checkpoint(out_dir: str | os.PathLike, step: int, state: dict, keep: int = 3) -> Path:
    """Write ``state`` as ``ckpt_<step>.pt`` and ``last.pt`` atomically; keep the newest
    ``keep`` numbered files (0 = keep all). Returns the numbered path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"ckpt_{step:07d}.pt"
    for target in (path, out / "last.pt"):
        with atomic_path(target) as tmp:
            torch.save(state, tmp)
    if keep > 0:
        for old in sorted(out.glob("ckpt_*.pt"))[:-keep]:
            old.unlink(missing_ok=True)
    return path


def latest_checkpoint(out_dir: str | os.PathLike) -> Optional[Path]:
    """``last.pt`` of a run folder, or None."""
    p = Path(out_dir) / "last.pt"
    return p if p.is_file() else None


def load_checkpoint(path: str | os.PathLike, preset_name: Optional[str] = None) -> dict:
    """Read a checkpoint without executing code; ModelError if truncated, foreign, or of
    another preset than ``preset_name``."""
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"checkpoint not found: {p}")
    try:
        ck = torch.load(str(p), map_location="cpu", weights_only=True)
    except Exception as exc:
        raise ModelError(f"{p}: not a readable checkpoint, truncated or corrupt ({exc})") from exc
    need = {"model", "preset", "step"}
    if not isinstance(ck, dict) or not need <= set(ck):
        raise ModelError(f"{p}: not a rapnet training checkpoint (needs keys {sorted(need)})")
    if preset_name is not None and ck["preset"].get("name") != preset_name:
        raise ModelError(
            f"{p}: checkpoint is for preset {ck['preset'].get('name')!r}, the config asks for {preset_name!r}"
        )
    return ck
