"""Helpers shared by the ONNX tests (tests/runtime, tests/nets, tests/test_roi.py)."""

from __future__ import annotations


def make_net(preset: str = "luo9n", seed: int = 0):
    """A Luo network with random weights and non-trivial batch-norm statistics (eval mode)."""
    import torch

    from rapnet.nets.luo import LuoNet

    torch.manual_seed(seed)
    net = LuoNet(preset).eval()
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.2, 0.2)
                m.running_var.uniform_(0.5, 2.0)
                m.weight.uniform_(0.5, 1.5)
                m.bias.uniform_(-0.2, 0.2)
    return net


def export_model(path, preset: str = "luo9n", seed: int = 0):
    """Export :func:`make_net` to ``path``; returns (net, path)."""
    from rapnet.nets.onnx_export import export_onnx

    net = make_net(preset, seed)
    export_onnx(net, path, info={"steps": 0, "note": "test"})
    return net, path
