"""Network weights on disk: safetensors files that carry their preset.

A weights file holds the tower's tensors (batch-norm running statistics included) and, as
safetensors string metadata, ``preset`` (the :class:`LuoPreset` as JSON) and ``info``
(free JSON: training summary). Nothing in it is executed when loaded. Training
checkpoints (optimiser state and all) live in :mod:`rapnet.train.checkpoint`; both loaders
accept either file, so a training checkpoint can be matched with directly.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional

import torch

from rapnet.errors import ModelError
from rapnet.io.atomic import atomic_path
from rapnet.nets.luo import LuoNet, LuoPreset, get_preset

__all__ = ["save_weights", "load_weights", "load_state_into", "preset_from_dict", "shipped_weights"]

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"


def preset_from_dict(d: dict) -> LuoPreset:
    """A :class:`LuoPreset` from its ``to_dict()`` form (ModelError if malformed)."""
    try:
        return LuoPreset(**{**d, "kernels": tuple(d["kernels"])})
    except (TypeError, KeyError) as exc:
        raise ModelError(f"weights carry a malformed preset {d!r}: {exc}") from exc


def save_weights(path: str | os.PathLike, net: LuoNet, info: Optional[dict] = None) -> Path:
    """Write ``net``'s weights to a safetensors file, atomically. Returns the path."""
    from safetensors.torch import save_file

    tensors = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    meta = {"preset": json.dumps(net.preset.to_dict()), "info": json.dumps(info or {})}
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=meta)
    return Path(path)


def _read_safetensors(path: Path) -> tuple[dict, dict]:
    from safetensors import safe_open

    try:
        with safe_open(str(path), framework="pt") as fh:
            meta = fh.metadata() or {}
            tensors = {k: fh.get_tensor(k) for k in fh.keys()}
    except Exception as exc:  # safetensors raises its own error types
        raise ModelError(f"{path}: not a readable safetensors weights file ({exc})") from exc
    return tensors, meta


def _read_torch(path: Path) -> tuple[dict, dict]:
    try:
        ck = torch.load(str(path), map_location="cpu", weights_only=True)
    except Exception as exc:
        raise ModelError(f"{path}: not a readable checkpoint, truncated or corrupt ({exc})") from exc
    if not isinstance(ck, dict) or "model" not in ck or "preset" not in ck:
        raise ModelError(f"{path}: a torch file but not a rapnet checkpoint (no 'model'/'preset')")
    return ck["model"], {"preset": json.dumps(ck["preset"]), "info": json.dumps(ck.get("info", {}))}


def load_state_into(net: LuoNet, state: dict, source: str = "weights") -> None:
    """Load a state dict into ``net``; a mismatch (another preset) is a ModelError."""
    try:
        net.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).splitlines()[0]
        raise ModelError(f"{source} do not fit preset {net.preset.name!r}: {first}") from exc


def load_weights(path: str | os.PathLike, preset: Optional[str | LuoPreset] = None) -> LuoNet:
    """Load a network (eval mode) from a safetensors file or a training checkpoint.

    Args:
        path: ``.safetensors`` weights or a ``.pt`` training checkpoint.
        preset: if given, the file must be of this preset (ModelError otherwise).
    """
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"weights file not found: {p}")
    tensors, meta = _read_safetensors(p) if p.suffix == ".safetensors" else _read_torch(p)
    if "preset" not in meta:
        raise ModelError(f"{p}: no preset in the file's metadata; not rapnet weights")
    stored = preset_from_dict(json.loads(meta["preset"]))
    if preset is not None:
        want = get_preset(preset) if isinstance(preset, str) else preset
        if want.name != stored.name:
            raise ModelError(f"{p}: weights are for preset {stored.name!r}, expected {want.name!r}")
    net = LuoNet(stored)
    load_state_into(net, tensors, str(p))
    net.info = json.loads(meta.get("info", "{}"))  # type: ignore[attr-defined]
    return net.eval()


def shipped_weights(preset: str) -> Path:
    """Path of the weights shipped in ``rapnet/weights/`` for ``preset`` (ModelError if none)."""
    p = WEIGHTS_DIR / f"{preset}.safetensors"
    if not p.is_file():
        have = sorted(q.stem for q in WEIGHTS_DIR.glob("*.safetensors")) if WEIGHTS_DIR.is_dir() else []
        raise ModelError(f"no shipped weights for preset {preset!r} in {WEIGHTS_DIR}; shipped: {have}")
    return p
