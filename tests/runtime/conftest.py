"""A small exported model (random weights, non-trivial batch norm) for the runtime tests."""

from __future__ import annotations

import pytest
import rapnet_tests_onnx_nets  # registered by tests/conftest.py


@pytest.fixture(scope="session")
def net_and_model(tmp_path_factory):
    return rapnet_tests_onnx_nets.export_model(tmp_path_factory.mktemp("onnx") / "luo9n.onnx")
