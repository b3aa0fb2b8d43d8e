"""A small exported model (random weights, non-trivial batch norm) for the runtime tests."""

from __future__ import annotations

import pytest

from onnx_nets import export_model


@pytest.fixture(scope="session")
def net_and_model(tmp_path_factory):
    return export_model(tmp_path_factory.mktemp("onnx") / "luo9n.onnx")
