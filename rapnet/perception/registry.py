"""Detectors by name: ``build_detector("onnx:bricks")``, ``build_detector("colour")``.

A name maps to a factory ``factory(**params) -> Detector``. ``onnx:NAME`` is built in:
``NAME`` is a model shipped in ``rapnet/weights/NAME.onnx`` (``onnx:bricks``, the BrickNet
trained on rendered bins) or a path to any ``.onnx`` file that follows the contract of
:mod:`rapnet.perception.onnx_detector`; its params are :class:`OnnxDetectorConfig`
fields (defaults: what the model's metadata recommends) and :class:`ModelIO` overrides. Other detectors register themselves with
:func:`register_detector` when their module is imported; modules named in
:data:`LAZY` are imported the first time their name is asked for.

>>> "onnx:bricks" in list_detectors()
True
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Callable

from rapnet.errors import ConfigError

__all__ = ["register_detector", "build_detector", "list_detectors", "shipped_detector_model", "LAZY"]

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"

#: detector name -> module that registers it on import (kept light: nothing loads until asked)
LAZY: dict[str, str] = {"colour": "rapnet.perception.detect"}

_REGISTRY: dict[str, Callable] = {}


def register_detector(name: str, factory: Callable, *, overwrite: bool = False) -> None:
    """Make ``factory(**params) -> Detector`` available as ``name`` (lower case, no ``onnx:``)."""
    if not isinstance(name, str) or not name or name != name.strip().lower() or name.startswith("onnx:"):
        raise ConfigError(f"detector name must be a non-empty lower-case string not starting with 'onnx:', got {name!r}")
    if name in _REGISTRY and not overwrite and _REGISTRY[name] is not factory:
        raise ConfigError(f"detector {name!r} is already registered; pass overwrite=True to replace it")
    _REGISTRY[name] = factory


def shipped_detector_model(name: str) -> Path:
    """``rapnet/weights/<name>.onnx`` (ConfigError listing the shipped ones if absent)."""
    p = WEIGHTS_DIR / f"{name}.onnx"
    if not p.is_file():
        known = ", ".join(f"onnx:{n}" for n in _shipped()) or "none"
        raise ConfigError(f"no shipped detector model {name!r} ({p}); shipped: {known}; or give a path: onnx:/path/model.onnx")
    return p


def _shipped() -> list[str]:
    """Stems of the shipped ONNX files that are detectors (metadata ``rapnet_format``)."""
    out = []
    for p in sorted(WEIGHTS_DIR.glob("*.onnx")):
        try:
            import onnx

            meta = {m.key: m.value for m in onnx.load(str(p), load_external_data=False).metadata_props}
        except Exception:  # unreadable files are not listed; building them reports why
            continue
        if meta.get("rapnet_format", "").startswith("rapnet-detector/"):
            out.append(p.stem)
    return out


def list_detectors() -> list[str]:
    """Registered names, the lazily registered ones and ``onnx:<shipped model>``, sorted."""
    return sorted(set(_REGISTRY) | set(LAZY) | {f"onnx:{n}" for n in _shipped()})


def build_detector(name: str, **params):
    """The detector called ``name``, built with ``params``.

    Raises:
        ConfigError: unknown name (the message lists the known ones), or a lazily
            registered module that is not installed.
        ModelError: an ``onnx:`` model that is missing, truncated or not of the contract.
    """
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(f"detector name must be a non-empty string, got {name!r}")
    if name.startswith("onnx:"):
        from rapnet.perception.onnx_detector import OnnxDetector

        ref = name[len("onnx:"):]
        path = Path(ref) if (ref.endswith(".onnx") or "/" in ref) else shipped_detector_model(ref)
        return OnnxDetector(path, **params)
    if name not in _REGISTRY and name in LAZY:
        try:
            importlib.import_module(LAZY[name])
        except ImportError as exc:
            raise ConfigError(f"detector {name!r} needs module {LAZY[name]}, which is not available ({exc})") from exc
    if name not in _REGISTRY:
        raise ConfigError(f"unknown detector {name!r}; known: {', '.join(list_detectors())}")
    return _REGISTRY[name](**params)
