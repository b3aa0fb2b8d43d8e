"""Shared fixtures: the development data folder and small synthetic pairs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def _register_onnx_nets() -> None:
    """Make tests/onnx_nets.py importable as ``rapnet_tests_onnx_nets`` for every test module
    (the suite imports test modules with --import-mode=importlib, so tests/ is not on sys.path)."""
    import importlib.util
    import sys

    name = "rapnet_tests_onnx_nets"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name("onnx_nets.py"))
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)


_register_onnx_nets()
SHARED_STEREO = REPO.parent / "shared" / "data" / "stereo"


@pytest.fixture
def shared_stereo() -> Path:
    """The Middlebury development set beside the checkout (skips where it is absent)."""
    if not SHARED_STEREO.is_dir():
        pytest.skip(f"development data not found at {SHARED_STEREO}")
    return SHARED_STEREO


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
