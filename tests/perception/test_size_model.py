import dataclasses
import math

import cv2
import numpy as np
import pytest

from rapnet.errors import ConfigError, ShapeError
from rapnet.perception.size_model import (CROP_PX, N_CHANNELS, N_SCALARS, NONE, SIZE_CLASSES, SizeModel,
                                          size_input, size_scalars)


def _rotated_brick(long_mm, short_mm, angle_deg, z=0.4, f=457.0, shape=(160, 200)):
    """A filled rectangle of the given size in mm at depth z, turned by angle_deg, and its corners."""
    ppm = f / z / 1000.0
    rect = ((100.0, 80.0), (long_mm * ppm, short_mm * ppm), angle_deg)
    corners = cv2.boxPoints(rect)
    mask = np.zeros(shape, np.uint8)
    cv2.fillPoly(mask, [np.round(corners).astype(np.int32)], 1)
    return mask.astype(bool), corners


def test_the_input_turns_the_long_side_along_the_rows_at_one_pixel_per_mm():
    mask, corners = _rotated_brick(31.8, 15.8, 35.0)
    left = np.zeros(mask.shape + (3,), np.uint8)
    left[mask] = (40, 80, 160)
    height = np.where(mask, 0.0113, 0.0).astype(np.float32)
    height[:10] = np.nan
    x = size_input(left, height, mask, None, corners, 0.4, 457.0)
    assert x.shape == (N_CHANNELS, CROP_PX, CROP_PX) and x.dtype == np.float32
    m = x[3] > 0.5
    ys, xs = np.nonzero(m)
    assert abs((xs.max() - xs.min() + 1) - 31.8) <= 2 and abs((ys.max() - ys.min() + 1) - 15.8) <= 2
    assert abs(xs.mean() - CROP_PX / 2) < 1.5 and abs(ys.mean() - CROP_PX / 2) < 1.5
    inner = cv2.erode(m.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    # brightness over twice the top face's mean: the face itself reads 0.5 whatever the light,
    # its colour (the channels' ratios) kept
    assert x[:3][:, inner].mean() == pytest.approx(0.5, abs=0.01)
    assert np.allclose(x[:3][:, inner].mean(1) / x[0][inner].mean(), [1, 2, 4], atol=0.01)
    brighter = size_input((left.astype(int) * 3 // 2).astype(np.uint8), height, mask, None, corners, 0.4, 457.0)
    assert brighter[:3][:, inner].mean() == pytest.approx(0.5, abs=0.01)
    assert np.allclose(x[5][inner], 0.0113 / 0.02, atol=0.01)


def test_the_input_of_a_region_matches_that_of_the_whole_image():
    mask, corners = _rotated_brick(23.8, 7.8, -20.0)
    left = np.random.default_rng(0).integers(0, 255, mask.shape + (3,), np.uint8)
    height = np.random.default_rng(1).random(mask.shape).astype(np.float32) * 0.02
    whole = size_input(left, height, mask, None, corners, 0.4, 457.0)
    x0, y0 = 40, 30
    part = size_input(left[y0:, x0:], height[y0:, x0:], mask[y0:, x0:], None, corners, 0.4, 457.0, origin=(x0, y0))
    assert np.allclose(whole, part, atol=1e-5)


def test_bad_inputs_are_refused():
    mask, corners = _rotated_brick(31.8, 15.8, 0.0)
    left = np.zeros(mask.shape + (3,), np.uint8)
    h = np.zeros(mask.shape, np.float32)
    with pytest.raises(ShapeError, match="empty"):
        size_input(left, h, np.zeros_like(mask), None, corners, 0.4, 457.0)
    with pytest.raises(ShapeError, match="share"):
        size_input(left[:-1], h, mask, None, corners, 0.4, 457.0)
    with pytest.raises(ShapeError, match="corners"):
        size_input(left, h, mask, None, corners[:3], 0.4, 457.0)
    with pytest.raises(ConfigError, match="positive"):
        size_input(left, h, mask, None, corners, 0.0, 457.0)


def test_the_scalars_carry_the_rules_size_and_its_cost_of_each_size():
    v = size_scalars((0.0318, 0.0158), 0.0096, 0.0113, 0.9, 0.4, False, "2x4")
    assert v.shape == (N_SCALARS,)
    onehot, costs = v[7:12], v[12:]
    assert onehot.tolist() == [float(s == "2x4") for s in SIZE_CLASSES]
    assert costs[SIZE_CLASSES.index("2x4")] == pytest.approx(0.0, abs=1e-6)
    assert min(costs[i] for i, s in enumerate(SIZE_CLASSES) if s != "2x4") > 0.1    # cm


def _export(tmp_path, **meta):
    torch = pytest.importorskip("torch")
    from rapnet.train.sizenet import SizeNet, export_sizenet

    torch.manual_seed(0)
    net = SizeNet(width=8)
    path = export_sizenet(net, tmp_path / "sizes.onnx")
    if meta:
        import onnx
        m = onnx.load(str(path))
        for p in m.metadata_props:
            if p.key in meta:
                p.value = meta[p.key]
        onnx.save(m, str(path))
    return net, path


def test_an_exported_model_gives_the_networks_probabilities(tmp_path):
    torch = pytest.importorskip("torch")
    net, path = _export(tmp_path)
    model = SizeModel(path)
    rng = np.random.default_rng(0)
    x = rng.random((3, N_CHANNELS, CROP_PX, CROP_PX), np.float32)
    s = rng.random((3, N_SCALARS), np.float32)
    with torch.no_grad():
        want = torch.softmax(net(torch.from_numpy(x), torch.from_numpy(s)), 1).numpy()
    got = model.probabilities(x, s)
    assert got.shape == (3, len(SIZE_CLASSES) + 1)
    assert np.allclose(got, want, atol=1e-5)
    with pytest.raises(ShapeError):
        model.probabilities(x[:, :3], s)


def test_with_flips_the_probabilities_are_the_mean_over_the_window_and_its_three_flips(tmp_path):
    pytest.importorskip("torch")
    _, path = _export(tmp_path)
    model = SizeModel(path)
    rng = np.random.default_rng(1)
    x = rng.random((2, N_CHANNELS, CROP_PX, CROP_PX), np.float32)
    x[..., :20] *= 3    # brighter on one side: a flip is another picture
    s = rng.random((2, N_SCALARS), np.float32)
    views = [x, x[..., ::-1], x[:, :, ::-1], x[:, :, ::-1, ::-1]]
    want = np.mean([model.probabilities(np.ascontiguousarray(v), s) for v in views], axis=0)
    got = model.probabilities(x, s, flips=True)
    assert got.shape == (2, len(SIZE_CLASSES) + 1)
    assert np.allclose(got, want, atol=1e-6) and np.allclose(got.sum(1), 1.0, atol=1e-5)
    assert np.abs(got - model.probabilities(x, s)).max() > 1e-4  # the flips change the answer


def refuses_a_missing_or_truncated_file(kind, path, tmp_path, missing="not found"):
    """``kind`` (a crop model class) refuses a file that is not there and ``path`` cut short."""
    with pytest.raises(ConfigError, match=missing):
        kind(tmp_path / "none.onnx")
    cut = tmp_path / "cut.onnx"
    cut.write_bytes(path.read_bytes()[:2000])
    with pytest.raises(ConfigError, match="cannot be read"):
        kind(cut)


def test_a_missing_truncated_or_foreign_model_file_is_a_clear_error(tmp_path):
    _, path = _export(tmp_path)
    refuses_a_missing_or_truncated_file(SizeModel, path, tmp_path)
    _, other = _export(tmp_path, crop_px="48")
    with pytest.raises(ConfigError, match="do not match"):
        SizeModel(other)


class _Opinion:
    """A stand-in size model that names one size (or ``none``) with a given probability for every target."""

    path = "stub.onnx"

    def __init__(self, size, p):
        self.size, self.p = size, p
        self.flips = None

    def probabilities(self, images, scalars, flips=False):
        self.flips = flips
        out = np.full((len(images), len(SIZE_CLASSES) + 1), (1 - self.p) / len(SIZE_CLASSES), np.float32)
        out[:, SIZE_CLASSES.index(self.size) if self.size != NONE else len(SIZE_CLASSES)] = self.p
        return out


def _locate_2x4(opinion, short_m=0.0158, long_m=0.0318, **config):
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.types import StereoCalibration

    from .conftest import B, F, config_for
    from .test_pipeline import _textured_pair

    red = (20, 20, 200)
    left, right, masks = _textured_pair([(red, (0.0, 0.0), long_m, short_m, 0.3, 0.0096)])
    H, W = masks.shape
    calib = StereoCalibration.ideal(W, H, 2 * math.degrees(math.atan(W / 2 / F)), B)
    cfg = config_for({"bright_red": red})
    if opinion is not None:
        cfg = dataclasses.replace(cfg, size_model=opinion, **config)
    (t,) = BrickLocator(cfg, calib, "sad").locate(left, right).targets
    return t


def test_a_confident_opinion_of_a_size_that_fits_the_footprint_is_taken():
    rule = _locate_2x4(None)
    assert rule.ok and rule.detection.size == "2x4"
    t = _locate_2x4(_Opinion("1x4", 0.95))   # a 1x4 on its side: 31.8 x 11.3 mm, within the tolerance
    assert t.ok and t.detection.size == "1x4" and t.extra["size_rule"] == "2x4"
    assert t.extra["size_model_p"] == pytest.approx(0.95)
    assert np.linalg.norm(t.centre_cam_m[:2] - rule.centre_cam_m[:2]) < 0.002
    for flips in (False, True):   # the config says whether the model reads the window's flips too
        opinion = _Opinion("1x4", 0.95)
        _locate_2x4(opinion, crop_model_flips=flips)
        assert opinion.flips is flips


def test_an_opinion_that_is_unsure_or_does_not_fit_leaves_the_rules_size():
    t = _locate_2x4(_Opinion("1x4", 0.6))
    assert t.detection.size == "2x4" and "size_rule" not in t.extra
    t = _locate_2x4(_Opinion("2x6", 0.99))   # 47.8 mm long: the footprint does not fit
    assert t.ok and t.detection.size == "2x4" and "size_rule" not in t.extra
    assert t.extra["size_model_p"] == pytest.approx(0.01 / len(SIZE_CLASSES))


def test_a_target_the_model_takes_for_no_brick_is_no_brick_where_the_config_says_so():
    from rapnet.bench.localisation import score_scene
    from rapnet.perception.types import Status

    t = _locate_2x4(_Opinion(NONE, 0.97), size_model_none=0.95)
    assert t.status == Status.NOT_A_BRICK and not t.ok and "size model takes it for no brick" in t.reason
    assert t.centre_cam_m is None and t.centre_base_m is None   # no brick, no position
    assert t.extra["size_model_none_p"] == pytest.approx(0.97)
    unsure = _locate_2x4(_Opinion(NONE, 0.9), size_model_none=0.95)
    assert unsure.ok and unsure.detection.size == "2x4"
    off = _locate_2x4(_Opinion(NONE, 0.97))   # no size_model_none: the model only sizes
    assert off.ok and off.detection.size == "2x4"

    class Scene:   # the target lies on no brick: no claim, no false one either
        masks = np.zeros_like(t.detection.mask, np.int32)
        objects = []
    assert score_scene(Scene, [t]) == [] and score_scene(Scene, [off]) == [{"kind": "claim", "match": False}]


def test_a_brick_of_no_size_within_the_tolerance_takes_the_looser_fit_only_where_the_model_agrees():
    from rapnet.perception.pipeline import LOOSE_TOLERANCE
    from rapnet.perception.types import Status

    wide = 0.026   # a 2x4 with a neighbour's sliver along its side: 30.5 x 27.1 mm, 5.6 mm off on average
    assert _locate_2x4(None, wide).status == Status.UNKNOWN_SIZE
    off = _locate_2x4(_Opinion("2x4", 0.9), wide)   # no size_model_loose: the rule alone sizes it
    assert off.status == Status.UNKNOWN_SIZE and off.centre_cam_m is None
    t = _locate_2x4(_Opinion("2x4", 0.9), wide, size_model_loose=0.6)
    assert t.ok and t.detection.size == "2x4" and t.centre_cam_m is not None
    assert t.doubt and "size model" in t.doubt and f"{LOOSE_TOLERANCE:g} times" in t.doubt   # picked last
    assert t.extra["size_loose"] and t.extra["size_model_p"] == pytest.approx(0.9)
    for other in (_Opinion("2x6", 0.9), _Opinion("2x4", 0.5), _Opinion(NONE, 0.9)):   # the model disagrees or is unsure
        u = _locate_2x4(other, wide, size_model_loose=0.6)
        assert u.status == Status.UNKNOWN_SIZE and u.centre_cam_m is None


def test_a_sure_opinion_of_a_size_that_fits_only_the_looser_tolerance_is_taken_with_a_doubt():
    from rapnet.perception.pipeline import LOOSE_TOLERANCE

    near = 0.040   # measured 38.6 x 16.5 mm: a 2x4 by the rule, within 5 mm of a 2x6 on average
    rule = _locate_2x4(None, long_m=near)
    assert rule.ok and rule.detection.size == "2x4" and not rule.doubt
    within = _locate_2x4(_Opinion("2x6", 0.9), long_m=near)   # no size_model_loose: the tolerance alone
    assert within.detection.size == "2x6" and within.extra["size_rule"] == "2x4" and not within.doubt
    far = 0.036   # measured 34.6 x 16.5 mm: 13 mm short of a 2x6, 7 mm on average, within twice 5 mm
    assert _locate_2x4(None, long_m=far).detection.size == "2x4"
    assert _locate_2x4(_Opinion("2x6", 0.9), long_m=far).detection.size == "2x4"
    t = _locate_2x4(_Opinion("2x6", 0.9), long_m=far, size_model_loose=0.6)
    assert t.ok and t.detection.size == "2x6" and t.extra["size_rule"] == "2x4"
    assert f"within {LOOSE_TOLERANCE:g} times" in t.doubt   # picked last
    unsure = _locate_2x4(_Opinion("2x6", 0.5), long_m=far, size_model_loose=0.6)   # above the confidence, below loose
    assert unsure.detection.size == "2x4" and not unsure.doubt


def test_with_relabel_a_sure_opinion_that_fits_neither_tolerance_takes_its_size_and_keeps_the_footprints_place():
    from rapnet.perception.config import PerceptionConfig

    rule = _locate_2x4(None)
    t = _locate_2x4(_Opinion("2x6", 0.99), size_model_relabel=0.9)   # 47.8 mm long: fits neither way
    assert t.ok and t.detection.size == "2x6" and t.extra["size_rule"] == "2x4"
    assert "does not fit" in t.doubt and "fitted as a 2x4" in t.doubt   # picked last, and says why
    assert np.allclose(t.centre_cam_m, rule.centre_cam_m) and t.footprint_m == rule.footprint_m
    assert t.extra["size_model_p"] == pytest.approx(0.99)
    unsure = _locate_2x4(_Opinion("2x6", 0.8), size_model_relabel=0.9)   # above the confidence (0.7), below relabel
    assert unsure.detection.size == "2x4" and not unsure.doubt and "size_rule" not in unsure.extra
    same = _locate_2x4(_Opinion("2x4", 0.99), size_model_relabel=0.9)   # the rule's own size: nothing to relabel
    assert same.detection.size == "2x4" and not same.doubt
    with pytest.raises(ConfigError, match="size_model_relabel"):
        PerceptionConfig(size_model_relabel=1.5)


def test_with_unknown_a_brick_of_no_size_even_loosely_is_located_as_the_models_size_where_it_is_sure():
    from rapnet.perception.config import PerceptionConfig
    from rapnet.perception.types import Status

    square = 0.040   # measured 40 x 31.8 mm: 12 mm off a 2x4 on average, beyond twice the tolerance
    for opinion in (None, _Opinion("2x4", 0.9)):
        rule = _locate_2x4(opinion, square, size_model_loose=0.6) if opinion else _locate_2x4(None, square)
        assert rule.status == Status.UNKNOWN_SIZE and rule.centre_cam_m is None
    t = _locate_2x4(_Opinion("2x4", 0.9), square, size_model_loose=0.6, size_model_unknown=0.7)
    assert t.ok and t.detection.size == "2x4" and t.centre_cam_m is not None and t.extra["size_unknown"]
    assert "does not fit" in t.doubt and "position is that of the footprint" in t.doubt   # picked last, and says why
    assert t.extra["size_model_p"] == pytest.approx(0.9) and t.extra["size_rule"] is None
    for other in (_Opinion("2x4", 0.6), _Opinion(NONE, 0.9)):   # unsure, or no brick: no size, no position
        u = _locate_2x4(other, square, size_model_loose=0.6, size_model_unknown=0.7)
        assert u.status == Status.UNKNOWN_SIZE and u.centre_cam_m is None
    wide = 0.026   # within twice the tolerance of a 2x4, where the model sees a 2x6: the looser fit disagrees
    assert _locate_2x4(_Opinion("2x6", 0.9), wide, size_model_loose=0.6).status == Status.UNKNOWN_SIZE
    w = _locate_2x4(_Opinion("2x6", 0.9), wide, size_model_loose=0.6, size_model_unknown=0.7)
    assert w.ok and w.detection.size == "2x6" and "fitted as a 2x4" in w.doubt
    with pytest.raises(ConfigError, match="size_model_unknown"):
        PerceptionConfig(size_model_unknown=0.0)


def test_the_shipped_config_names_the_shipped_model_and_a_saved_copy_keeps_it(tmp_path):
    from rapnet.perception.config import load_perception_config, save_perception_config

    cfg = load_perception_config()
    assert isinstance(cfg.size_model, SizeModel) and cfg.size_model.path.resolve().name == "sizes.onnx"
    save_perception_config(tmp_path / "sub" / "mine.yaml", cfg)
    again = load_perception_config(tmp_path / "sub" / "mine.yaml")
    assert again.size_model.path.resolve() == cfg.size_model.path.resolve()
    assert again.size_model_confidence == cfg.size_model_confidence
    assert again.size_model_none == cfg.size_model_none == 0.9
    assert again.size_model_loose == cfg.size_model_loose == 0.6
    assert again.crop_model_flips is cfg.crop_model_flips is True


def test_a_config_naming_a_missing_model_or_a_bad_confidence_is_a_clear_error(tmp_path):
    from rapnet.perception.config import PerceptionConfig, default_config_path, load_perception_config

    text = default_config_path().read_text().replace("../../weights/sizes.onnx", "nowhere.onnx")
    (tmp_path / "b.yaml").write_text(text)
    (tmp_path / "bricks.colour.npz").write_bytes((default_config_path().parent / "bricks.colour.npz").read_bytes())
    with pytest.raises(ConfigError, match="nowhere.onnx not found"):
        load_perception_config(tmp_path / "b.yaml")
    with pytest.raises(ConfigError, match="size_model_confidence"):
        PerceptionConfig(size_model_confidence=0.0)
    with pytest.raises(ConfigError, match="size_model_none"):
        PerceptionConfig(size_model_none=1.5)
    with pytest.raises(ConfigError, match="size_model_loose"):
        PerceptionConfig(size_model_loose=0.0)
    with pytest.raises(ConfigError, match="expected a SizeModel"):
        PerceptionConfig(size_model="sizes.onnx")
