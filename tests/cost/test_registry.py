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


def test_import_for_sad_loads_no_network_runtime_and_tunes_nothing():
    """``import rapnet.cost`` and a SAD volume load neither torch nor onnxruntime and leave the process alone."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import os, sys, numpy as np, rapnet.cost as c\n"
        "img = np.random.default_rng(0).integers(0, 255, (12, 20), np.uint8)\n"
        "cv = c.compute_cost('sad', img, img, 0, 4, window=3)\n"
        "assert 'luo' in c.list_costs() and 'luo-onnx' in c.list_costs()\n"
        "print(cv.shape, [m for m in ('torch', 'onnxruntime', 'rapnet.nets.learned', 'rapnet.runtime')\n"
        "      if m in sys.modules], os.environ.get('OMP_WAIT_POLICY'))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    repo = Path(__file__).resolve().parents[2]
    env["PYTHONPATH"] = str(repo) + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run([sys.executable, "-c", code], cwd=repo, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-800:]
    assert r.stdout.strip() == "(12, 20, 4) [] None", r.stdout


def test_lazy_cost_loads_on_first_look_up():
    register_cost("test-lazy", "rapnet.cost.classical:ssd")
    try:
        assert "test-lazy" in _REGISTRY and isinstance(_REGISTRY["test-lazy"], str)
        from rapnet.cost.classical import ssd

        assert get_cost("test-lazy") is ssd and _REGISTRY["test-lazy"] is ssd
        assert cost_parameters("test-lazy") == cost_parameters("ssd")
    finally:
        _REGISTRY.pop("test-lazy", None)
    register_cost("test-lazy", "rapnet.cost.classical:no_such_cost")
    try:
        with pytest.raises(ConfigError, match="cannot load"):
            get_cost("test-lazy")
    finally:
        _REGISTRY.pop("test-lazy", None)
    with pytest.raises(ConfigError, match="module:function"):
        register_cost("test-lazy", "rapnet.cost.classical.ssd")
