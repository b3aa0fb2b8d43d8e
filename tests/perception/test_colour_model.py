import dataclasses
import math

import numpy as np
import pytest

from rapnet.errors import ConfigError, ShapeError
from rapnet.perception.colour import classifier_features
from rapnet.perception.colour_model import N_CHANNELS, N_SCALARS, ColourModel, colour_input, colour_scalars
from rapnet.perception.size_model import CROP_PX

from .test_size_model import _rotated_brick, refuses_a_missing_or_truncated_file


def test_the_input_keeps_the_level_and_divides_the_gains_out():
    mask, corners = _rotated_brick(31.8, 15.8, 35.0)
    left = np.full(mask.shape + (3,), 30, np.uint8)
    left[mask] = (40, 80, 160)
    x = colour_input(left, mask, None, corners, 0.4, 457.0, (1.0, 1.0, 1.0))
    assert x.shape == (N_CHANNELS, CROP_PX, CROP_PX) and x.dtype == np.float32
    inner = x[3] > 0.99
    assert abs(int(inner.any(0).sum()) - 32) <= 3       # the long side along the rows, 1 px/mm
    assert np.allclose(x[:3][:, inner].mean(1), np.array([40, 80, 160]) / 255, atol=0.01)
    # the level stays (white and light grey differ by it); a camera's gains go
    gains = np.array([0.9, 1.1, 1.25])
    shot = np.clip(left * gains, 0, 255).astype(np.uint8)
    y = colour_input(shot, mask, None, corners, 0.4, 457.0, gains)
    assert np.allclose(y[:3][:, inner].mean(1), x[:3][:, inner].mean(1), atol=0.01)
    brighter = colour_input((left.astype(int) * 3 // 2).astype(np.uint8), mask, None, corners, 0.4, 457.0, (1, 1, 1))
    assert brighter[2][inner].mean() == pytest.approx(1.5 * x[2][inner].mean(), rel=0.02)
    top = mask.copy()
    top[:, :100] = False
    assert 0 < colour_input(left, mask, top, corners, 0.4, 457.0, (1, 1, 1))[4].sum() < x[4].sum()


def test_bad_inputs_are_refused():
    mask, corners = _rotated_brick(31.8, 15.8, 0.0)
    left = np.zeros(mask.shape + (3,), np.uint8)
    with pytest.raises(ShapeError, match="empty"):
        colour_input(left, np.zeros_like(mask), None, corners, 0.4, 457.0, (1, 1, 1))
    with pytest.raises(ShapeError, match="share"):
        colour_input(left[:-1], mask, None, corners, 0.4, 457.0, (1, 1, 1))
    with pytest.raises(ConfigError, match="gains"):
        colour_input(left, mask, None, corners, 0.4, 457.0, (1, 0, 1))
    with pytest.raises(ConfigError, match="gains"):
        colour_input(left, mask, None, corners, 0.4, 457.0, (1, np.nan, 1))


def test_the_scalars_are_the_classifiers_features_and_the_log_gains():
    top = np.array([[60.0, 10.0, 40.0], [90.0, 0.0, 2.0]], np.float32)
    side = top - 10
    clipped = np.array([[False, False, True], [True, True, True]])
    v = colour_scalars(top, side, clipped, (0.8, 1.0, 1.2))
    assert v.shape == (2, N_SCALARS) and v.dtype == np.float32
    assert np.allclose(v[:, :15], classifier_features(("top", "side", "clip"), top, side, clipped))
    assert np.allclose(v[:, 15:], np.log([0.8, 1.0, 1.2]))


def _export(tmp_path, names=("white", "bright_red", "light_bluish_grey")):
    torch = pytest.importorskip("torch")
    from rapnet.train.colournet import colour_head
    from rapnet.train.sizenet import SizeNet, export_sizenet

    torch.manual_seed(0)
    head = colour_head(names)
    net = SizeNet(width=8, head=head)
    return net, export_sizenet(net, tmp_path / "colours.onnx", head)


def test_an_exported_model_gives_the_networks_probabilities(tmp_path):
    torch = pytest.importorskip("torch")
    net, path = _export(tmp_path)
    model = ColourModel(path)
    assert model.classes == ("white", "bright_red", "light_bluish_grey")
    rng = np.random.default_rng(0)
    x = rng.random((3, N_CHANNELS, CROP_PX, CROP_PX), np.float32)
    s = rng.random((3, N_SCALARS), np.float32)
    with torch.no_grad():
        want = torch.softmax(net(torch.from_numpy(x), torch.from_numpy(s)), 1).numpy()
    assert np.allclose(model.probabilities(x, s), want, atol=1e-5)


def test_a_missing_truncated_or_foreign_model_file_is_a_clear_error(tmp_path):
    from rapnet.perception.size_model import SizeModel

    _, path = _export(tmp_path)
    refuses_a_missing_or_truncated_file(ColourModel, path, tmp_path, missing="colour model .* not found")
    with pytest.raises(ConfigError, match="do not match"):   # a colour model is no size model
        SizeModel(path)
    sizes = SizeModel.shipped
    from pathlib import Path
    with pytest.raises(ConfigError, match="image channels"):  # nor a size model a colour model
        ColourModel(Path(__file__).resolve().parents[2] / sizes)


class _Opinion:
    """A stand-in colour model that names one plastic with a given probability for every target."""

    path = "stub.onnx"

    def __init__(self, names, colour, p):
        self.classes, self.colour, self.p = tuple(names), colour, p
        self.seen, self.flips = 0, None

    def probabilities(self, images, scalars, flips=False):
        self.flips = flips
        assert images.shape[1:] == (N_CHANNELS, CROP_PX, CROP_PX) and scalars.shape == (len(images), N_SCALARS)
        self.seen += len(images)
        out = np.full((len(images), len(self.classes)), (1 - self.p) / (len(self.classes) - 1), np.float32)
        out[:, self.classes.index(self.colour)] = self.p
        return out


def _locate_three(opinion_of=None, configure=None, full=False):
    """Three bricks of three plastics, located with SAD; ``opinion_of(names)`` gives the colour
    model, ``configure(config)`` the config (default: :func:`config_for`'s). Returns the targets
    and the model, and with ``full`` the left image and the locator too."""
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.types import StereoCalibration

    from .conftest import B, F, config_for
    from .test_pipeline import _textured_pair

    colours = {"bright_red": (20, 20, 200), "bright_blue": (190, 80, 10), "bright_yellow": (40, 200, 230)}
    bricks = [(c, (x, 0.0), 0.0318, 0.0158, 0.3, 0.0096)
              for c, x in zip(colours.values(), (-0.05, 0.0, 0.05))]
    left, right, masks = _textured_pair(bricks)
    H, W = masks.shape
    calib = StereoCalibration.ideal(W, H, 2 * math.degrees(math.atan(W / 2 / F)), B)
    cfg = config_for(colours)
    if configure is not None:
        cfg = configure(cfg)
    model = None if opinion_of is None else opinion_of(cfg.colour_names)
    if model is not None:
        cfg = dataclasses.replace(cfg, colour_model=model)
    locator = BrickLocator(cfg, calib, "sad")
    targets = locator.locate(left, right).targets
    return (targets, model, left, locator) if full else (targets, model)


def test_a_confident_opinion_of_another_plastic_is_taken_and_an_unsure_one_is_not():
    plain, _ = _locate_three()
    assert sorted(t.detection.colour for t in plain if t.ok) == ["bright_blue", "bright_red", "bright_yellow"]
    sure, model = _locate_three(lambda names: _Opinion(names, "bright_red", 0.9))
    assert model.seen == 3 and model.flips is False   # config_for's: the window alone
    ok = [t for t in sure if t.ok]
    assert [t.detection.colour for t in ok] == ["bright_red"] * 3
    assert sorted(t.extra["colour_classifier"] for t in ok if "colour_classifier" in t.extra) == ["bright_blue",
                                                                                                   "bright_yellow"]
    assert all(t.extra["colour_model_p"] == pytest.approx(0.9) for t in ok)
    assert all(t.detection.score == pytest.approx(0.9) for t in ok if "colour_classifier" in t.extra)
    unsure, _ = _locate_three(lambda names: _Opinion(names, "bright_red", 0.4))   # the default threshold is 0.5
    assert [t.detection.colour for t in unsure if t.ok] == [t.detection.colour for t in plain if t.ok]
    assert not any("colour_classifier" in t.extra for t in unsure)


def test_pooled_opinions_take_the_plastic_both_find_likely_and_the_weight_decides_between_them():
    from rapnet.perception.pipeline import pooled_colour

    p = np.array([0.6, 0.4, 0.0])   # the model: the first plastic, not sure; rules the third out
    q = np.array([0.1, 0.8, 0.1])   # the classifier: the second
    k, share = pooled_colour(p, q, 0.5)
    assert k == 1 and share == pytest.approx(np.sqrt(0.32) / (np.sqrt(0.06) + np.sqrt(0.32) + np.sqrt(1e-7)), rel=1e-4)
    assert pooled_colour(p, q, 0.9)[0] == 0   # weighted towards the model, its plastic
    assert pooled_colour(p, q, 0.1)[0] == 1
    assert pooled_colour(np.array([0.0, 1.0]), np.array([1.0, 0.0]), 0.5)[1] == pytest.approx(0.5)  # no veto


def _three_plastics_classifier(cfg):
    """A classifier fitted to the Gaussians' own colours, sure of each (as the shipped one is of
    a plain, evenly lit brick)."""
    from rapnet.perception.colour import fit_colour_classifier

    rng = np.random.default_rng(0)
    lab = np.concatenate([np.asarray(c.mean) + rng.normal(0, 3, (60, 3)) for c in cfg.colours]).astype(np.float32)
    names = [c.name for c in cfg.colours for _ in range(60)]
    return fit_colour_classifier(lab, names, epochs=300, names=tuple(cfg.colour_names))


def test_with_a_weight_the_classifier_keeps_a_plastic_it_is_sure_of_unless_the_model_weighs_far_more():
    """The switch rule takes a 0.9 opinion against any classifier; pooled with equal weights, a
    classifier sure of each brick keeps its plastics, and weighted nearly all to the model the
    model's plastic stands again."""

    def located(weight):
        def opinion(names):
            return _Opinion(names, "bright_red", 0.9)
        targets, _ = _locate_three(opinion, lambda cfg: dataclasses.replace(
            cfg, colour_classifier=_three_plastics_classifier(cfg), colour_model_weight=weight))
        return [t for t in targets if t.ok]

    switch = located(None)
    assert [t.detection.colour for t in switch] == ["bright_red"] * 3
    equal = located(0.5)
    assert sorted(t.detection.colour for t in equal) == ["bright_blue", "bright_red", "bright_yellow"]
    assert not any("colour_classifier" in t.extra for t in equal)
    assert all(t.extra["colour_model_p"] < 0.1 for t in equal if t.detection.colour != "bright_red")
    # a target's score is its plastic's share of the pooled opinions: below the classifier's own
    # probability where the model thinks the plastic unlikely
    alone, _ = _locate_three(None, lambda cfg: dataclasses.replace(cfg, colour_classifier=_three_plastics_classifier(cfg)))
    q = {t.detection.colour: t.detection.score for t in alone if t.ok}
    assert all(0.5 < t.detection.score < q[t.detection.colour] for t in equal if t.detection.colour != "bright_red")
    model_heavy = located(0.99)
    assert [t.detection.colour for t in model_heavy] == ["bright_red"] * 3
    assert sorted(t.extra["colour_classifier"] for t in model_heavy if "colour_classifier" in t.extra) == [
        "bright_blue", "bright_yellow"]
    assert all(0.5 < t.detection.score <= 1.0 for t in model_heavy)


def test_the_opinions_read_again_after_locating_give_the_plastics_the_pipeline_named():
    """What a bench replays (``rapnet.bench.colour_rules``): the inputs that ``recoloured`` read do
    not depend on the colours it gave, so both opinions read again from the located targets give
    the pipeline's plastics, under either rule."""
    from rapnet.perception.geometry import Rig
    from rapnet.perception.pipeline import classifier_names, colour_inputs, colour_opinions, pooled_colour

    finals = {}
    for weight in (None, 0.5):
        targets, model, left, loc = _locate_three(
            lambda names: _Opinion(names, "bright_red", 0.7),
            lambda cfg: dataclasses.replace(cfg, colour_classifier=_three_plastics_classifier(cfg),
                                            colour_model_weight=weight), full=True)
        cfg = loc.config
        inputs = colour_inputs(targets, left, cfg)
        named = [n is not None for n in classifier_names(inputs, cfg)]
        index, p, q = colour_opinions(inputs, named, left, cfg, Rig.from_calibration(loc.calib))
        assert len(index) == 3 and p.shape == q.shape == (3, 3)
        for i, pp, qq in zip(index, p, q):
            if weight is None:
                k = int(np.argmax(pp)) if pp.max() >= cfg.colour_model_confidence else int(np.argmax(qq))
            else:
                k = pooled_colour(pp, qq, weight)[0]
            assert model.classes[k] == inputs.targets[i].detection.colour
        finals[weight] = sorted(inputs.targets[i].detection.colour for i in index)
    assert finals[None] == ["bright_red"] * 3 and finals[0.5] == ["bright_blue", "bright_red", "bright_yellow"]


def test_the_config_refuses_a_model_of_other_colours_or_a_bad_confidence():
    from rapnet.perception.config import PerceptionConfig

    from .conftest import config_for

    cfg = config_for({"bright_red": (20, 20, 200), "bright_blue": (190, 80, 10)})
    with pytest.raises(ConfigError, match="colour_model: its colours"):
        dataclasses.replace(cfg, colour_model=_Opinion(("bright_red", "white"), "white", 0.9))
    with pytest.raises(ConfigError, match="colour_model_confidence"):
        PerceptionConfig(colour_model_confidence=1.5)
    for weight in (0.0, 1.0, -0.2):
        with pytest.raises(ConfigError, match="colour_model_weight"):
            PerceptionConfig(colour_model_weight=weight)
    with pytest.raises(ConfigError, match="expected a ColourModel"):
        PerceptionConfig(colour_model="colours.onnx")


def test_the_shipped_config_names_the_shipped_model_and_a_saved_copy_keeps_it(tmp_path):
    from rapnet.perception.config import load_perception_config, save_perception_config

    cfg = load_perception_config()
    assert isinstance(cfg.colour_model, ColourModel) and cfg.colour_model.path.resolve().name == "colours.onnx"
    assert cfg.colour_model.classes == tuple(cfg.colour_names)
    save_perception_config(tmp_path / "sub" / "mine.yaml", cfg)
    again = load_perception_config(tmp_path / "sub" / "mine.yaml")
    assert again.colour_model.path.resolve() == cfg.colour_model.path.resolve()
    assert again.colour_model_confidence == cfg.colour_model_confidence
    assert again.colour_model_weight == cfg.colour_model_weight == 0.5


def test_refitting_the_colour_models_keeps_the_colour_model_only_for_the_same_palette(monkeypatch):
    from rapnet.perception import fit
    from rapnet.perception.config import load_perception_config

    base = load_perception_config()
    rng = np.random.default_rng(0)
    same = {c.name: rng.normal(c.mean, 2.0, (50, 3)) for c in base.colours}
    monkeypatch.setattr(fit, "collect_colour_pixels", lambda dirs, per_brick: same)
    assert fit.fit_config([], base).colour_model is base.colour_model
    fewer = dict(list(same.items())[:5])
    monkeypatch.setattr(fit, "collect_colour_pixels", lambda dirs, per_brick: fewer)
    cfg = fit.fit_config([], base)
    assert cfg.colour_model is None and cfg.colour_names == sorted(fewer)
