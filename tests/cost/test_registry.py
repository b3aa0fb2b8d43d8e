"""The cost registry: a new cost plugs in by name and is checked like the built-ins."""

from __future__ import annotations

import numpy as np
import pytest

from rapnet.cost import compute_cost, cost_parameters, get_cost, register_cost
from rapnet.cost.registry import _REGISTRY
from rapnet.errors import ConfigError, ShapeError
from rapnet.types import CostVolume


@pytest.fixture
def scratch_cost():
    def const(left, right, d_min, d_max, value: float = 1.0):
        h, w = left.shape[:2]
        return CostVolume(np.full((h, w, d_max - d_min), value, np.float32), d_min)

    register_cost("test-const", const)
    yield const
    _REGISTRY.pop("test-const", None)


def test_register_and_compute(scratch_cost):
    img = np.zeros((3, 5), np.uint8)
    assert get_cost("test-const") is scratch_cost
    assert cost_parameters("test-const") == {"value": 1.0}
    cv = compute_cost("test-const", img, img, 1, 4, value=2.5)
    assert cv.shape == (3, 5, 3) and cv.d_min == 1 and (cv.cost == 2.5).all()


def test_duplicate_name_refused(scratch_cost):
    with pytest.raises(ConfigError, match="already registered"):
        register_cost("test-const", lambda *a: None)
    with pytest.raises(ConfigError, match="lower-case"):
        register_cost("Bad Name", scratch_cost)


def test_wrong_output_shape_is_caught():
    def broken(left, right, d_min, d_max):
        return CostVolume(np.zeros((2, 2, 1), np.float32), d_min)

    register_cost("test-broken", broken)
    try:
        with pytest.raises(ShapeError, match="expected a CostVolume \\(3, 5, 2\\)"):
            compute_cost("test-broken", np.zeros((3, 5)), np.zeros((3, 5)), 0, 2)
    finally:
        _REGISTRY.pop("test-broken", None)
