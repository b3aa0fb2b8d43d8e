"""BrickNet: shapes, the peak decoding (known answer), export to ONNX and back through OnnxDetector."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from rapnet.perception.bricknet import OUT_STRIDE, BrickNet, BrickNetConfig, decode_peaks  # noqa: E402
from rapnet.errors import ConfigError, ModelError  # noqa: E402


def _net(classes=("red", "blue"), width=8, seed=0):
    torch.manual_seed(seed)
    return BrickNet(BrickNetConfig(classes, width)).eval()


def test_output_shapes():
    out = _net()(torch.rand(2, 3, 64, 96))
    assert out["heat"].shape == (2, 2, 16, 24) and out["seg"].shape == (2, 3, 16, 24)
    assert out["size"].shape == out["offset"].shape == (2, 2, 16, 24)


def test_config_checks():
    with pytest.raises(ConfigError, match="distinct"):
        BrickNetConfig(("a", "a"))
    with pytest.raises(ConfigError, match="width"):
        BrickNetConfig(("a",), width=2)


def test_decode_peaks_known_answer():
    heat = torch.full((1, 2, 8, 10), -10.0)
    heat[0, 1, 3, 4] = 2.0                  # a blue peak at cell (x=4, y=3)
    heat[0, 1, 3, 5] = 1.0                  # its neighbour: not a peak
    heat[0, 0, 6, 8] = 0.0                  # a red peak at (8, 6), score 0.5
    size = torch.zeros(1, 2, 8, 10)
    size[0, :, 3, 4] = torch.log(torch.tensor([3.0, 2.0]))
    off = torch.zeros(1, 2, 8, 10)
    off[0, :, 3, 4] = torch.tensor([0.25, 0.5])
    rows = decode_peaks(heat, size, off, k=3)[0]
    s = OUT_STRIDE
    assert rows.shape == (3, 6)
    assert rows[0, :4].tolist() == pytest.approx([(4 + 0.25 + 0.5) * s, (3 + 0.5 + 0.5) * s, 3 * s, 2 * s])
    assert rows[0, 5] == pytest.approx(torch.sigmoid(torch.tensor(2.0)).item())
    assert rows[1, 4] == pytest.approx(0.5) and rows[1, :2].tolist() == pytest.approx([8.5 * s, 6.5 * s])
    assert float(rows[2, 4:].max()) < 1e-3   # the third row is no peak (score ~0)


def test_export_matches_torch_and_runs_through_the_detector(tmp_path):
    pytest.importorskip("onnxruntime")
    from rapnet.perception.bricknet_export import export_bricknet, verify_bricknet
    from rapnet.perception.onnx_detector import OnnxDetector, OnnxDetectorConfig

    net = _net()
    with torch.no_grad():                    # a confident red peak everywhere the input is bright
        net.heat[2].bias[:] = torch.tensor([-3.0, -6.0])
    path = export_bricknet(net, tmp_path / "b.onnx", {"steps": 0}, k=20)
    x = np.random.default_rng(0).random((1, 3, 64, 80), dtype=np.float32)
    rep = verify_bricknet(net, path, [("random", x)], tol=1e-4, min_score=0.01, k=20)
    assert rep[0]["max_abs_diff"] < 1e-4
    det = OnnxDetector(path, OnnxDetectorConfig(score_threshold=0.0, nms_iou=1.0))
    assert det.io.classes == ("red/?", "blue/?") and det.io.stride == 16 and det.input_size is None
    img = (np.random.default_rng(1).random((50, 70, 3)) * 255).astype(np.uint8)   # padded to 64x80 inside
    found = det.detect(img)
    assert 0 < len(found) <= 20 and all(d.colour in ("red", "blue") and d.mask is not None for d in found)
    assert all(d.box.x + d.box.w <= 70 and d.box.y + d.box.h <= 50 for d in found)
    assert [d.score for d in found] == sorted((d.score for d in found), reverse=True)
    from rapnet.perception.bricknet_export import set_metadata

    set_metadata(path, score_threshold=0.42, class_agnostic_nms="true")
    again = OnnxDetector(path)
    assert again.config.score_threshold == 0.42 and again.config.class_agnostic_nms
    assert again.metadata["rapnet_format"] == "rapnet-detector/1" and again.io.classes == det.io.classes
    (tmp_path / "t.onnx").write_bytes(path.read_bytes()[:1000])
    with pytest.raises(ModelError):
        OnnxDetector(tmp_path / "t.onnx")
