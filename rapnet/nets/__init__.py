"""The Luo siamese network: towers, presets, correlation, the learned cost, weights files."""

from rapnet.nets.correlation import correlate, correlate_strip, right_strip, scores_to_cost, valid_mask
from rapnet.nets.cost import LuoCost, get_model, luo_cost
from rapnet.nets.luo import PRESETS, LuoNet, LuoPreset, get_preset, prepare_image, tower_flops
from rapnet.nets.weights import load_weights, save_weights, shipped_weights

__all__ = [
    "correlate", "correlate_strip", "right_strip", "scores_to_cost", "valid_mask",
    "LuoCost", "get_model", "luo_cost",
    "PRESETS", "LuoNet", "LuoPreset", "get_preset", "prepare_image", "tower_flops",
    "load_weights", "save_weights", "shipped_weights",
]
