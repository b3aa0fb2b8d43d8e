"""The Luo siamese network: towers, presets, correlation, the learned cost, weights files.

Names are loaded lazily so that ``rapnet.nets.learned.luo_cost`` (the cost registry's
``luo`` entry) can be imported without torch.
"""

from __future__ import annotations

import importlib

_WHERE = {
    "correlate": "correlation", "correlate_strip": "correlation", "right_strip": "correlation",
    "scores_to_cost": "correlation", "valid_mask": "correlation",
    "LuoCost": "cost", "get_model": "cost", "luo_cost": "learned",
    "PRESETS": "luo", "LuoNet": "luo", "LuoPreset": "luo", "get_preset": "luo",
    "prepare_image": "luo", "tower_flops": "luo",
    "load_weights": "weights", "save_weights": "weights", "shipped_weights": "weights",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"rapnet.nets.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'rapnet.nets' has no attribute {name!r}")
