"""The training loop on tiny synthetic data: it learns, checkpoints, and resumes exactly."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from rapnet.errors import ConfigError, ModelError
from rapnet.nets import load_weights
from rapnet.train.checkpoint import load_checkpoint
from rapnet.train.config import config_from_dict
from rapnet.train.loop import Trainer, lr_at
from rapnet.train.synthetic import write_synthetic_dataset


def _cfg(tmp_path, out="run", **over):
    d = {
        "model": {"preset": "luo9n"},
        "data": {"train": [str(tmp_path / "syn")], "crop_height": 8, "crop_width": 16,
                 "max_disp": 8, "val_fraction": 0.25,
                 "augment": {"noise": 0.01, "blur_prob": 0.0}},
        "optim": {"lr": 0.003, "schedule": "cosine", "warmup_steps": 2},
        "val": {"every": 0},
        "steps": 6, "batch_size": 2, "seed": 3, "out_dir": str(tmp_path / out),
        "checkpoint_every": 3, "log_every": 1, "progress": False, "threads": 1,
    }
    for k, v in over.items():
        d[k] = {**d.get(k, {}), **v} if isinstance(v, dict) else v
    return config_from_dict(d)


@pytest.fixture
def syn(tmp_path):
    write_synthetic_dataset(tmp_path / "syn", 8, seed=0, height=24, width=32, max_disp=8)
    return tmp_path


def test_resume_reaches_the_same_weights(syn):
    full = Trainer(_cfg(syn, "full"))
    full.run()
    part = Trainer(_cfg(syn, "part"))
    part.run(stop_after=3)  # "interrupted" after the step-3 checkpoint
    resumed = Trainer(_cfg(syn, "part"), resume=True)
    assert resumed.step == 3
    resumed.run()
    a = load_weights(syn / "full" / "final.safetensors").state_dict()
    b = load_weights(syn / "part" / "final.safetensors").state_dict()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    rows = [json.loads(line) for line in (syn / "part" / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == list(range(1, 7))
    assert (syn / "part" / "metrics.csv").is_file() and (syn / "part" / "curves.png").is_file()


def test_training_lowers_the_loss_and_validates(syn):
    cfg = _cfg(syn, steps=40, optim={"lr": 0.01}, val={"every": 40, "max_rendered": 2},
               checkpoint_every=0)
    t = Trainer(cfg)
    t.run()
    rows = [r for r in t.log.rows if "loss" in r]
    # the soft target's own entropy (~1.29 nats) bounds the loss from below
    assert np.mean([r["loss"] for r in rows[-10:]]) < np.mean([r["loss"] for r in rows[:5]]) - 0.1
    assert np.mean([r["acc2"] for r in rows[-10:]]) > np.mean([r["acc2"] for r in rows[:5]]) + 0.04
    val = [r for r in t.log.rows if "render-syn/wta_bad2" in r]
    assert val and 0.0 <= val[-1]["render-syn/wta_bad2"] <= 1.0
    assert (syn / "run" / "best.safetensors").is_file()


def test_bad_configs_and_checkpoints(syn, tmp_path):
    with pytest.raises(ConfigError, match=r"config.data: unknown key\(s\) crop; allowed: augment"):
        config_from_dict({"data": {"crop": 3}})
    with pytest.raises(ConfigError, match="unknown key"):
        config_from_dict({"stepz": 3})
    with pytest.raises(ConfigError, match="optim.schedule"):
        config_from_dict({"optim": {"schedule": "linear"}})
    Trainer(_cfg(syn, "a", steps=2, checkpoint_every=2)).run()
    with pytest.raises(ModelError, match="preset 'luo9n', the config asks for 'luo9'"):
        Trainer(_cfg(syn, "a", model={"preset": "luo9"}), resume=True)
    p = syn / "a" / "last.pt"
    p.write_bytes(p.read_bytes()[:100])
    with pytest.raises(ModelError, match="truncated or corrupt"):
        load_checkpoint(p)


def test_lr_schedule():
    cfg = config_from_dict({"optim": {"lr": 1.0, "warmup_steps": 4, "schedule": "cosine", "min_lr_ratio": 0.0}}).optim
    assert lr_at(cfg, 0, 104) == 0.25 and lr_at(cfg, 4, 104) == 1.0
    assert abs(lr_at(cfg, 54, 104) - 0.5) < 1e-9 and lr_at(cfg, 104, 104) < 1e-9
    step = config_from_dict({"optim": {"lr": 1.0, "schedule": "step", "milestones": [2, 4], "gamma": 0.5}}).optim
    assert [lr_at(step, s, 10) for s in (0, 2, 5)] == [1.0, 0.5, 0.25]


def test_rescan_adds_scenes_rendered_while_training(tmp_path):
    write_synthetic_dataset(tmp_path / "syn", 2, seed=0, height=24, width=32, max_disp=8)
    cfg = _cfg(tmp_path, steps=4, data={"train": [str(tmp_path / "syn"), str(tmp_path / "later")],
                                        "rescan_every": 2, "val_fraction": 0.0},
               checkpoint_every=0)
    t = Trainer(cfg)  # the second folder does not exist yet: allowed with rescans
    assert t.sampler.sizes == [2, 0]
    write_synthetic_dataset(tmp_path / "later", 3, seed=1, height=24, width=32, max_disp=8)
    t.run()
    assert t.sampler.sizes == [2, 3]
    assert any(r.get("new_scenes") == 3 for r in t.log.rows)
    # a scene rewritten in place replaces its old copy instead of adding one
    import os
    import time

    scene = tmp_path / "later" / "scene0000"
    time.sleep(0.01)
    os.utime(scene / "left.png")
    assert t.rescan() == 1 and t.sampler.sizes == [2, 3]


def test_init_starts_from_given_weights_and_rejects_another_preset(syn):
    first = Trainer(_cfg(syn, "first"))
    first.run()
    start = syn / "first" / "final.safetensors"
    tuned = Trainer(_cfg(syn, "tuned", model={"init": str(start)}))
    a, b = load_weights(start).state_dict(), tuned.net.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    tuned.run()
    assert load_weights(syn / "tuned" / "final.safetensors").info["init"] == str(start)  # provenance
    fresh = Trainer(_cfg(syn, "fresh")).net.state_dict()
    assert not all(torch.equal(a[k], fresh[k]) for k in a)
    with pytest.raises(ModelError, match="luo9"):
        Trainer(_cfg(syn, "wrong", model={"preset": "luo9", "init": str(start)}))


def test_validation_keeps_the_configured_thread_count(syn):
    before = torch.get_num_threads()
    try:
        tr = Trainer(_cfg(syn, "threads", val={"every": 0, "max_rendered": 2}, threads=1))
        tr.train_step()
        assert tr.validate()  # SGM validation ran
        assert torch.get_num_threads() == 1
        assert tr.summary()["torch_threads"] == 1
    finally:
        torch.set_num_threads(before)


def test_the_shortcut_term_trains_on_crops_moved_along_the_gradient_and_ties_their_features(syn):
    plain = Trainer(_cfg(syn, "plain", checkpoint_every=0))
    moved = Trainer(_cfg(syn, "moved", checkpoint_every=0, shortcut={"epsilon": 0.5, "weight": 1.0}))
    assert moved.cfg.shortcut.epsilon == 0.5 and plain.cfg.shortcut.epsilon == 0.0
    start = {k: v.clone() for k, v in plain.net.state_dict().items()}
    assert all(torch.equal(start[k], v) for k, v in moved.net.state_dict().items())   # one seed, one start
    a, b = plain.train_step(), moved.train_step()
    # the same batch: the moved crops' loss (larger, since they moved uphill) and the feature term
    # come on top of the clean loss that the plain step reports alone
    assert b["loss"] > 2.0 * a["loss"] and a["acc2"] == b["acc2"]
    changed = [k for k, v in moved.net.state_dict().items() if v.dtype.is_floating_point
               and not torch.allclose(v, plain.net.state_dict()[k])]
    assert changed   # the extra terms moved the weights elsewhere
    with pytest.raises(ConfigError, match="shortcut"):
        _cfg(syn, "bad", shortcut={"epsilon": -0.1})


def test_max_scenes_caps_every_folder_or_each_its_own(tmp_path):
    write_synthetic_dataset(tmp_path / "syn", 5, seed=0, height=24, width=32, max_disp=8)
    write_synthetic_dataset(tmp_path / "more", 4, seed=1, height=24, width=32, max_disp=8)
    folders = [str(tmp_path / "syn"), str(tmp_path / "more")]
    one = _cfg(tmp_path, data={"train": folders, "val_fraction": 0.0, "max_scenes": 3})
    assert Trainer(one).sampler.sizes == [3, 3]
    each = _cfg(tmp_path, data={"train": folders, "val_fraction": 0.0, "max_scenes": [2, 0]})   # 0: all of them
    assert each.data.caps() == (2, 0) and Trainer(each).sampler.sizes == [2, 4]
    with pytest.raises(ConfigError, match="one per folder"):
        _cfg(tmp_path, data={"train": folders, "max_scenes": [2]})
    with pytest.raises(ConfigError, match="max_scenes must be >= 0"):
        _cfg(tmp_path, data={"train": folders, "max_scenes": [2, -1]})


def test_a_census_input_tower_trains_and_its_weights_load_with_their_preset(syn):
    cfg = _cfg(syn, "census", model={"preset": "luo9s", "census_input": 3, "kernels": [1, 3, 3, 3]},
               steps=3, checkpoint_every=0)
    assert cfg.model.build_preset().receptive_field == 9 and cfg.model.kernels == (1, 3, 3, 3)
    Trainer(cfg).run()
    net = load_weights(syn / "census" / "final.safetensors")
    assert net.preset.census_input == 3 and net.preset.kernels == (1, 3, 3, 3)
    assert type(net.tower[0]).__name__ == "SoftCensus"
    with pytest.raises(ConfigError, match="census_input"):
        config_from_dict({"model": {"preset": "luo9s", "census_input": 4}})
