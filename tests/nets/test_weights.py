"""Weights files: round trip, preset mismatch, truncated files."""

from __future__ import annotations

import pytest
import torch

from rapnet.errors import ModelError
from rapnet.nets import LuoNet, load_weights, save_weights


def test_round_trip(tmp_path):
    torch.manual_seed(0)
    net = LuoNet("luo9n")
    net.tower[1].running_mean.fill_(0.25)
    p = save_weights(tmp_path / "w.safetensors", net, {"steps": 12})
    back = load_weights(p, preset="luo9n")
    assert back.preset == net.preset and back.info == {"steps": 12}
    for (k, a), (k2, b) in zip(net.state_dict().items(), back.state_dict().items()):
        assert k == k2 and torch.equal(a, b)
    assert not back.training


def test_other_preset_is_model_error(tmp_path):
    p = save_weights(tmp_path / "w.safetensors", LuoNet("luo9n"))
    with pytest.raises(ModelError, match="preset 'luo9n', expected 'luo9'"):
        load_weights(p, preset="luo9")


def test_truncated_and_foreign_files(tmp_path):
    p = save_weights(tmp_path / "w.safetensors", LuoNet("luo9n"))
    data = p.read_bytes()
    (tmp_path / "t.safetensors").write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelError, match="not a readable safetensors"):
        load_weights(tmp_path / "t.safetensors")
    (tmp_path / "x.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ModelError, match="truncated or corrupt"):
        load_weights(tmp_path / "x.pt")
    torch.save({"a": torch.zeros(1)}, tmp_path / "y.pt")
    with pytest.raises(ModelError, match="not a rapnet checkpoint"):
        load_weights(tmp_path / "y.pt")
    with pytest.raises(ModelError, match="not found"):
        load_weights(tmp_path / "none.safetensors")


def test_state_of_another_preset_in_checkpoint(tmp_path):
    state = LuoNet("luo9").state_dict()
    torch.save({"model": state, "preset": LuoNet("luo9n").preset.to_dict()}, tmp_path / "c.pt")
    with pytest.raises(ModelError, match="do not fit preset 'luo9n'"):
        load_weights(tmp_path / "c.pt")
