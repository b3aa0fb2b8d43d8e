"""A small exported model (random weights, non-trivial batch norm) for the runtime tests."""

from __future__ import annotations

import pytest


def _load_helpers():
    """tests/onnx_nets.py by path (the suite imports test modules with --import-mode=importlib)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "onnx_nets.py"
    spec = importlib.util.spec_from_file_location("rapnet_tests_onnx_nets", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module



@pytest.fixture(scope="session")
def net_and_model(tmp_path_factory):
    return _load_helpers().export_model(tmp_path_factory.mktemp("onnx") / "luo9n.onnx")
