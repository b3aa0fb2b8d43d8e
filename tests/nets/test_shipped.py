"""The shipped weights: they load, and the luo presets recover a known shift."""

from __future__ import annotations

import numpy as np
import pytest

from rapnet.nets.weights import WEIGHTS_DIR, load_weights

SHIPPED = WEIGHTS_DIR / "luo9n.safetensors"
needs_weights = pytest.mark.skipif(not SHIPPED.is_file(), reason="no shipped luo9n weights")


@needs_weights
@pytest.mark.parametrize("name", ["luo9n", "luo9", "luo19n", "luo9s"])
def test_shipped_weights_load_with_their_card(name):
    net = load_weights(WEIGHTS_DIR / f"{name}.safetensors", preset=name)
    assert net.info.get("steps", 0) > 0
    assert (WEIGHTS_DIR / "MODEL_CARD.md").is_file()


@needs_weights
@pytest.mark.parametrize("preset", ["luo-wta", "luo-sgm", "luo19n-wta", "luo9-wta", "luo9-sgm"])
def test_presets_recover_a_shifted_texture(preset):
    import cv2

    from rapnet.stereo import StereoMatcher

    rng = np.random.default_rng(7)
    tex = cv2.GaussianBlur(rng.random((40, 90)).astype(np.float32), (0, 0), 1.0)
    tex = (255 * (tex - tex.min()) / (tex.max() - tex.min())).astype(np.uint8)
    d = 6
    left, right = tex[:, :-d], tex[:, d:]  # left(x) = right(x - d)
    disp = StereoMatcher.from_preset(preset).compute(left, right, 0, 16).data
    inner = disp[6:-6, 20:-6]
    assert np.mean(np.abs(inner - d) <= 1.0) > 0.9
