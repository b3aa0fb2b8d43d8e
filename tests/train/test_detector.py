"""Brick-detector training: targets (known answer), crops, the loss falling, resume, config."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from rapnet.errors import ConfigError, DatasetError  # noqa: E402
from rapnet.train.detector import DetectorTrainConfig, DetectorTrainer, load_bricknet, load_detector_config  # noqa: E402
from rapnet.train.detector_data import BinSample, DetSampler, load_bin_sample, make_targets  # noqa: E402

SCENE = Path(__file__).resolve().parents[2] / "rapnet" / "data" / "bin_scene" / "000000"
COLOURS = [(200, 30, 30), (30, 30, 200)]


def _synthetic(seed: int, n: int = 6, size: int = 96) -> BinSample:
    """Red and blue rectangles (ids 1..n) on a grey textured floor."""
    rng = np.random.default_rng(seed)
    img = rng.integers(90, 130, (size, size, 3)).astype(np.uint8)
    ids = np.zeros((size, size), np.uint16)
    table = np.zeros(n + 1, np.uint8)
    for i in range(1, n + 1):
        w, h = rng.integers(8, 20, 2)
        x, y = rng.integers(0, size - w), rng.integers(0, size - h)
        c = int(rng.integers(2))
        img[y:y + h, x:x + w] = COLOURS[c]
        ids[y:y + h, x:x + w] = i
        table[i] = c + 1
    return BinSample(img, ids, table, f"synthetic{seed}")


def test_make_targets_known_answer():
    ids = np.zeros((32, 48), np.uint16)
    ids[8:16, 20:32] = 1                     # box x 20..32, y 8..16: centre (26, 12) px
    heat, size, off, centre, seg = make_targets(ids, np.array([0, 2], np.uint8), 2, min_pixels=1)
    # centre in cells: u = 26/4 - 0.5 = 6.0, v = 12/4 - 0.5 = 2.5 -> cell (6, 2), offset (0, 0.5)
    assert centre[0].sum() == 1 and centre[0, 2, 6] == 1 and heat[1, 2, 6] == 1.0 and heat[0].max() == 0
    assert size[:, 2, 6].tolist() == pytest.approx([math.log(3.0), math.log(2.0)])
    assert off[:, 2, 6].tolist() == pytest.approx([0.0, 0.5])
    assert seg.shape == (8, 12) and set(np.unique(seg)) == {0, 2} and (seg == 2).sum() == 6
    assert 0 < heat[1, 3, 6] < 1                       # the Gaussian around it
    assert make_targets(ids, np.array([0, 2], np.uint8), 2, min_pixels=200)[3].sum() == 0


def test_sampler_is_deterministic_and_shaped():
    s = DetSampler([_synthetic(0), _synthetic(1)], 2, crop=(48, 64))
    a, b = s.sample(np.random.default_rng(3), 4), s.sample(np.random.default_rng(3), 4)
    assert a.image.shape == (4, 3, 48, 64) and a.heat.shape == (4, 2, 12, 16) and a.seg.shape == (4, 12, 16)
    assert np.array_equal(a.image, b.image) and np.array_equal(a.heat, b.heat)
    assert a.image.min() >= 0 and a.image.max() <= 1 and a.centre.sum() > 0
    with pytest.raises(DatasetError, match="multiples of 16"):
        DetSampler([_synthetic(0)], 2, crop=(50, 64))


def test_load_bundled_scene():
    s = load_bin_sample(SCENE, ["white", "orange"])
    assert s.image.shape == (480, 640, 3) and s.ids.shape == (480, 640)
    assert set(np.unique(s.cls_of_id)) == {0, 1, 2}    # white, orange, and everything else


def _cfg(tmp_path, **kw):
    base = dict(classes=("red", "blue"), width=8, crop=(64, 64), batch_size=4, steps=40, lr=5e-3, warmup_steps=2,
                out_dir=str(tmp_path / "run"), checkpoint_every=3, log_every=5, threads=1, progress=False, seed=1)
    return DetectorTrainConfig(**{**base, **kw})


def test_loss_falls(tmp_path):
    tr = DetectorTrainer(_cfg(tmp_path), samples=[_synthetic(i) for i in range(4)])
    losses = [tr.train_step()["loss"] for _ in range(40)]
    assert np.mean(losses[-8:]) < 0.6 * np.mean(losses[:4])


def test_resume_reaches_the_same_weights(tmp_path):
    samples = [_synthetic(i) for i in range(3)]
    full = DetectorTrainer(_cfg(tmp_path / "a", steps=6), samples=samples)
    full.run()
    part = DetectorTrainer(_cfg(tmp_path / "b", steps=6), samples=samples)
    part.run(stop_after=3)
    resumed = DetectorTrainer(_cfg(tmp_path / "b", steps=6), resume=True, samples=samples)
    assert resumed.step == 3
    resumed.run()
    for k, v in full.net.state_dict().items():
        assert torch.equal(v, resumed.net.state_dict()[k]), k
    net, info = load_bricknet(tmp_path / "b" / "run" / "last.pt")
    assert info["steps"] == 6 and net.cfg.classes == ("red", "blue")
    assert (tmp_path / "b" / "run" / "metrics.csv").is_file()


def test_config(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("data: [/nowhere]\nsteps: 10\ncrop: [64, 96]\n")
    cfg = load_detector_config(p, steps=20)
    assert cfg.steps == 20 and cfg.crop == (64, 96) and cfg.classes[0] == "white"
    p.write_text("stpes: 10\n")
    with pytest.raises(ConfigError, match="stpes"):
        load_detector_config(p)
    with pytest.raises(ConfigError, match="crop"):
        DetectorTrainConfig(crop=(50, 64))
    with pytest.raises(DatasetError, match="not found"):
        DetectorTrainer(DetectorTrainConfig(data=(str(tmp_path / "none"),), progress=False))
