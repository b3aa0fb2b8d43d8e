import numpy as np
import pytest

torch = pytest.importorskip("torch")

from rapnet.perception.colour_model import N_CHANNELS, N_SCALARS, ColourModel  # noqa: E402
from rapnet.perception.size_model import CROP_PX  # noqa: E402
from rapnet.train.colournet import colour_head  # noqa: E402
from rapnet.train.sizenet import export_sizenet, train_sizenet  # noqa: E402

NAMES = ("white", "light_bluish_grey", "tan")


def test_the_colour_net_learns_the_level_that_tells_white_from_grey_and_its_export_agrees(tmp_path):
    """Plastics that differ only in brightness: a network trained with brightness changes could
    not learn them; the colour head trains without."""
    rng = np.random.default_rng(0)

    def samples(n):
        label = rng.integers(0, len(NAMES), n)
        level = np.array([0.9, 0.6, 0.75])[label] + rng.normal(0, 0.02, n)
        image = rng.normal(0, 0.02, (n, N_CHANNELS, CROP_PX, CROP_PX)).astype(np.float32)
        image[:, :3, 24:40, 16:48] += level[:, None, None, None]
        return {"image": image.astype(np.float16), "scalars": np.zeros((n, N_SCALARS), np.float32),
                "label": label.astype(np.int64), "rule": np.zeros(n, np.int64)}

    head = colour_head(NAMES)
    train, val = samples(512), samples(128)
    net = train_sizenet(train, val, tmp_path / "run", epochs=4, batch_size=32, width=8, progress=False, head=head)
    rows = [__import__("json").loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert rows[-1]["colour_accuracy"] > 0.9
    assert rows[-1]["classifier_accuracy"] == pytest.approx(np.mean(val["label"] == 0))
    model = ColourModel(export_sizenet(net, tmp_path / "colours.onnx", head))
    assert model.classes == NAMES
    p = model.probabilities(val["image"].astype(np.float32), val["scalars"])
    assert np.mean(p.argmax(1) == val["label"]) > 0.9


def test_the_samples_of_a_scene_are_its_located_bricks_labelled_with_their_plastic(tmp_path):
    import dataclasses
    import os
    os.environ.setdefault("MUJOCO_GL", "egl")
    from rapnet.io import load_calibration
    from rapnet.perception.config import load_perception_config
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.perception.truth import brick_truths, load_rendered_scene
    from rapnet.sim.capture import write_cell_samples
    from rapnet.train.colournet import scene_samples

    (d,) = write_cell_samples(tmp_path, seed=11, count=1, progress=False)
    scene = load_rendered_scene(d)
    config = dataclasses.replace(load_perception_config(), size_model=None, colour_model=None)
    locator = BrickLocator(config, load_calibration(tmp_path / "rig.yaml"), "sad")
    s = scene_samples(locator, scene)
    n = len(s["label"])
    assert n >= 3 and s["image"].shape == (n, N_CHANNELS, CROP_PX, CROP_PX) and s["scalars"].shape == (n, N_SCALARS)
    names = config.colour_names
    assert {names[k] for k in s["label"]} <= {b.colour for b in brick_truths(scene)}
    assert np.mean(s["rule"] == s["label"]) >= 0.5   # the classifier names most of them right
    assert np.all(s["image"][:, 3].sum((1, 2)) > 20)  # each window holds its target's mask


def test_the_training_program_takes_the_colour_head(tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "train" / "train_sizenet.py"
    spec = importlib.util.spec_from_file_location("train_sizenet", path)
    prog = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(prog)
    assert prog.DEFAULT_DATA["colour"] == ("luo-onnx-roi:5611-5660",)
    assert prog.main(["--head", "colour", "--data", "5611"]) == 2
    assert "expected PRESET:SEEDS" in capsys.readouterr().err
