"""Domain randomisation: textures, camera effects and scene configs are seeded and checked."""

import numpy as np
import pytest

from rapnet.errors import ConfigError
from rapnet.render.config import BinConfig, load_scene_config
from rapnet.render.sensor import SensorConfig, apply_sensor, draw_sensor
from rapnet.render.textures import KINDS, make_texture, photo_paths, random_texture


@pytest.mark.parametrize("kind", KINDS)
def test_textures_are_seeded_images(kind):
    a, ia = make_texture(kind, np.random.default_rng(5), 64)
    b, ib = make_texture(kind, np.random.default_rng(5), 64)
    c, _ = make_texture(kind, np.random.default_rng(6), 64)
    assert a.shape == (64, 64, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    assert ia == ib and ia["kind"] == kind
    assert not np.array_equal(a, c)


def test_weak_texture_is_weak_and_others_are_not():
    weak, _ = make_texture("weak", np.random.default_rng(1), 128)
    noise, _ = make_texture("dead_leaves", np.random.default_rng(1), 128)
    assert weak.astype(float).std(axis=(0, 1)).max() < 6
    assert noise.astype(float).std() > 20


def test_photographs_are_found_offline():
    paths = photo_paths()
    assert paths, "no photographs: scikit-image or matplotlib sample data missing"
    assert not any("motorcycle" in p for p in paths)  # real stereo pairs are not textures
    img, info = make_texture("photo", np.random.default_rng(0), 64)
    assert "file" in info and img.std() > 5


def test_random_texture_respects_weights():
    kinds = {random_texture(np.random.default_rng(i), 16, {"stripes": 1.0, "weak": 0.0})[1]["kind"] for i in range(10)}
    assert kinds == {"stripes"}
    with pytest.raises(ConfigError, match="unknown texture kind"):
        make_texture("plaid", np.random.default_rng(0))


def test_sensor_identity_and_effects():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (40, 50, 3), dtype=np.uint8)
    ident = {"gain": 1.0, "wb_rgb": [1, 1, 1], "gamma": 1.0, "blur_sigma_px": 0.0, "noise_read": 0.0,
             "noise_shot": 0.0, "jpeg_quality": 0, "noise_seed": 1}
    np.testing.assert_array_equal(apply_sensor(img, ident), img)
    darker = apply_sensor(img, dict(ident, gain=0.5))
    assert np.abs(darker.astype(int) - img // 2).max() <= 1
    noisy = apply_sensor(img, dict(ident, noise_read=3.0))
    assert 2.0 < (noisy.astype(float) - img).std() < 4.0
    np.testing.assert_array_equal(noisy, apply_sensor(img, dict(ident, noise_read=3.0)))
    s = draw_sensor(np.random.default_rng(3), SensorConfig())
    assert set(s) == {"supersample", "left", "right"} and s["left"]["gain"] != s["right"]["gain"]
    assert s["supersample"] in (1, 2)
    assert s == draw_sensor(np.random.default_rng(3), SensorConfig())


def test_scene_configs_load_and_reject_bad_input(tmp_path):
    for fam in ("bin", "flying", "rooms"):
        load_scene_config(fam)
    assert load_scene_config("bin").bricks == (5, 40)
    p = tmp_path / "s.yaml"
    p.write_text("family: bin\nbrick_count: [1, 2]\n")
    with pytest.raises(ConfigError, match=r"unknown key\(s\)"):
        load_scene_config("bin", p)
    p.write_text("family: flying\n")
    with pytest.raises(ConfigError, match="flying"):
        load_scene_config("bin", p)
    p.write_text("sensor:\n  jpeg_p: 2.0\n")
    with pytest.raises(ConfigError, match="jpeg_p"):
        load_scene_config("rooms", p)
    with pytest.raises(ConfigError, match="brick_sizes"):
        BinConfig(brick_sizes=("3x3",))
    with pytest.raises(ConfigError, match="unknown scene family"):
        load_scene_config("forest")
