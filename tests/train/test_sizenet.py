import numpy as np
import pytest

torch = pytest.importorskip("torch")

from rapnet.errors import ConfigError  # noqa: E402
from rapnet.perception.size_model import CROP_PX, N_CHANNELS, N_SCALARS, SizeModel  # noqa: E402
from rapnet.train.sizenet import CLASSES, export_sizenet, load_samples, train_sizenet  # noqa: E402


def _samples(n, seed):
    """Samples whose class shows in the image: a bright square whose side grows with the class."""
    rng = np.random.default_rng(seed)
    label = rng.integers(0, len(CLASSES), n)
    image = rng.normal(0, 0.05, (n, N_CHANNELS, CROP_PX, CROP_PX)).astype(np.float16)
    for i, k in enumerate(label):
        h = 3 + 4 * int(k)
        image[i, :, 32 - h:32 + h, 32 - h:32 + h] += 1
    return {"image": image, "scalars": rng.normal(0, 1, (n, N_SCALARS)).astype(np.float32),
            "label": label.astype(np.int64), "rule": np.full(n, -1, np.int64)}


def test_the_size_net_learns_and_its_export_agrees(tmp_path):
    train, val = _samples(384, 0), _samples(96, 1)
    net = train_sizenet(train, val, tmp_path / "run", epochs=3, batch_size=32, width=8, progress=False)
    rows = [__import__("json").loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2, 3]
    assert rows[-1]["size_accuracy"] > 0.9 and rows[-1]["loss"] < rows[0]["loss"]
    model = SizeModel(export_sizenet(net, tmp_path / "sizes.onnx"))
    p = model.probabilities(val["image"].astype(np.float32), val["scalars"])
    assert np.mean(p.argmax(1) == val["label"]) > 0.9


def test_a_stopped_run_resumes_as_the_uninterrupted_one(tmp_path):
    train = _samples(128, 2)
    whole = train_sizenet(train, None, tmp_path / "a", epochs=2, batch_size=32, width=8, progress=False)
    first = train_sizenet(train, None, tmp_path / "b", epochs=2, batch_size=32, width=8, progress=False,
                          max_minutes=1e-9)   # stops after its first epoch
    assert (tmp_path / "b" / "metrics.jsonl").read_text().count("\n") == 1
    assert not all(torch.equal(a, b) for a, b in zip(first.state_dict().values(), whole.state_dict().values()))
    resumed = train_sizenet(train, None, tmp_path / "b", epochs=2, batch_size=32, width=8, progress=False, resume=True)
    for (k, a), b in zip(whole.state_dict().items(), resumed.state_dict().values()):
        assert torch.equal(a, b), k


def test_too_few_or_no_samples_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="fewer than a batch"):
        train_sizenet(_samples(10, 3), None, tmp_path, batch_size=32, progress=False)
    with pytest.raises(ConfigError, match="no crop-model samples"):
        load_samples([])


def test_the_samples_of_a_scene_are_its_located_targets_labelled_by_the_brick_under_them(tmp_path):
    import dataclasses
    import os
    os.environ.setdefault("MUJOCO_GL", "egl")
    from rapnet.io import load_calibration
    from rapnet.perception.config import load_perception_config
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.perception.truth import brick_truths, load_rendered_scene
    from rapnet.sim.capture import write_cell_samples
    from rapnet.train.sizenet import scene_samples

    (d,) = write_cell_samples(tmp_path, seed=11, count=1, progress=False)
    scene = load_rendered_scene(d)
    config = dataclasses.replace(load_perception_config(), size_model=None)
    locator = BrickLocator(config, load_calibration(tmp_path / "rig.yaml"), "sad")
    s = scene_samples(locator, scene)
    n = len(s["label"])
    assert n >= 3 and s["image"].shape == (n, N_CHANNELS, CROP_PX, CROP_PX) and s["scalars"].shape == (n, N_SCALARS)
    sizes = {b.size for b in brick_truths(scene)}
    named = [CLASSES[k] for k in s["label"] if CLASSES[k] != "none"]
    assert len(named) >= n // 2 and set(named) <= sizes
    assert np.mean(s["rule"] == s["label"]) >= 0.5   # the rule reads most of them right


def test_the_training_program_reads_its_seed_lists_and_refuses_data_without_a_preset(capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "train" / "train_sizenet.py"
    spec = importlib.util.spec_from_file_location("train_sizenet", path)
    prog = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(prog)
    assert prog._seeds("5611-5613,5620") == [5611, 5612, 5613, 5620]
    assert prog.main(["--data", "5611-5613"]) == 2
    assert "expected PRESET:SEEDS" in capsys.readouterr().err
