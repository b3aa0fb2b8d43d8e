"""Two CPU processes under torchrun (gloo): the run completes and both data streams are saved."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from rapnet.nets import load_weights
from rapnet.train.checkpoint import load_checkpoint
from rapnet.train.synthetic import write_synthetic_dataset

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_torchrun_two_processes(tmp_path):
    write_synthetic_dataset(tmp_path / "syn", 4, seed=0, height=24, width=32, max_disp=8)
    cfg = {
        "model": {"preset": "luo9n"},
        "data": {"train": [str(tmp_path / "syn")], "crop_height": 8, "crop_width": 16,
                 "max_disp": 8, "val_fraction": 0.0},
        "val": {"every": 0}, "steps": 4, "batch_size": 2, "out_dir": str(tmp_path / "run"),
        "checkpoint_every": 2, "log_every": 1, "progress": False, "threads": 1, "device": "cpu",
    }
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--standalone",
           str(REPO / "train" / "train.py"), "--config", str(tmp_path / "c.yaml")]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    ck = load_checkpoint(tmp_path / "run" / "last.pt")
    assert ck["step"] == 4 and len(ck["gen"]) == 2 and ck["gen"][0] != ck["gen"][1]
    assert ck["info"]["world_size"] == 2
    load_weights(tmp_path / "run" / "final.safetensors", preset="luo9n")
