"""The shipped ONNX model: present with the shipped weights, equal to them, and it matches."""

from __future__ import annotations

import numpy as np
import pytest

from rapnet.runtime.cost import WEIGHTS_DIR

SHIPPED = sorted(WEIGHTS_DIR.glob("*.safetensors")) if WEIGHTS_DIR.is_dir() else []


@pytest.mark.skipif(not SHIPPED, reason="no shipped weights")
@pytest.mark.parametrize("weights", SHIPPED, ids=lambda p: p.stem)
def test_shipped_onnx_is_the_export_of_the_shipped_weights(weights):
    pytest.importorskip("torch")
    from rapnet.nets.onnx_export import verification_images, verify_onnx
    from rapnet.nets.weights import load_weights

    onnx_path = weights.with_suffix(".onnx")
    assert onnx_path.is_file(), f"export it: python export/export_onnx.py --checkpoint {weights} --out {onnx_path}"
    verify_onnx(load_weights(weights), onnx_path, verification_images(None))  # raises if stale


@pytest.mark.skipif(not (WEIGHTS_DIR / "luo9n.onnx").is_file(), reason="no shipped luo9n.onnx")
@pytest.mark.parametrize("preset", ["luo-onnx-wta", "luo-onnx-sgm", "luo9s-onnx-sgm", "luo9s-onnx-roi",
                                    "luo9c-onnx-sgm", "luo9c-onnx-roi"])
def test_onnx_presets_recover_a_shifted_texture(preset):
    import cv2

    from rapnet.stereo import StereoMatcher

    rng = np.random.default_rng(7)
    tex = cv2.GaussianBlur(rng.random((40, 90)).astype(np.float32), (0, 0), 1.0)
    tex = (255 * (tex - tex.min()) / (tex.max() - tex.min())).astype(np.uint8)
    d = 6
    left, right = tex[:, :-d], tex[:, d:]  # right(x) = tex(x + d), so left(x) = right(x - d)
    disp = StereoMatcher.from_preset(preset).compute(left, right, 0, 16).data
    assert np.mean(np.abs(disp[6:-6, 20:-6] - d) <= 1.0) > 0.9
