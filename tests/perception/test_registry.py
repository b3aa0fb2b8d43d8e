"""Detectors by name."""

from __future__ import annotations


import pytest

from rapnet.errors import ConfigError, ModelError
from rapnet.perception import registry
from rapnet.perception.registry import build_detector, list_detectors, register_detector


def test_register_and_build(monkeypatch):
    monkeypatch.setattr(registry, "_REGISTRY", {})

    class Fixed:
        def __init__(self, n=1):
            self.n = n

        def detect(self, image, disparity=None):
            return []

    register_detector("fixed", Fixed)
    assert build_detector("fixed", n=3).n == 3 and "fixed" in list_detectors()
    with pytest.raises(ConfigError, match="already registered"):
        register_detector("fixed", lambda: None)
    with pytest.raises(ConfigError, match="lower-case"):
        register_detector("Fixed", Fixed)
    with pytest.raises(ConfigError, match="unknown detector 'nope'.*fixed"):
        build_detector("nope")


def test_lazy_module_missing(monkeypatch):
    monkeypatch.setattr(registry, "_REGISTRY", {})
    monkeypatch.setitem(registry.LAZY, "ghost", "rapnet.perception.no_such_module")
    with pytest.raises(ConfigError, match="needs module rapnet.perception.no_such_module"):
        build_detector("ghost")


def test_onnx_by_path_and_errors(tmp_path):
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper, numpy_helper
    import numpy as np

    x = helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, "H", "W"])
    y = helper.make_tensor_value_info("detections", TensorProto.FLOAT, [1, 1, 5])
    g = helper.make_graph([helper.make_node("ReduceMean", ["images"], ["z"], keepdims=0),
                           helper.make_node("Mul", ["z", "zero"], ["z0"]),
                           helper.make_node("Add", ["rows", "z0"], ["detections"])], "g", [x], [y],
                          [numpy_helper.from_array(np.array([[[8, 8, 4, 4, 0.9]]], np.float32), "rows"),
                           numpy_helper.from_array(np.zeros((), np.float32), "zero")])
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)])
    m.ir_version = 8
    path = tmp_path / "one.onnx"
    onnx.save(m, str(path))
    det = build_detector(f"onnx:{path}", classes=["lime"], score_threshold=0.5)
    assert [d.colour for d in det.detect(np.zeros((32, 32, 3), np.uint8))] == ["lime"]
    with pytest.raises(ConfigError, match="unknown parameter"):
        build_detector(f"onnx:{path}", classes=["lime"], thresh=0.5)
    with pytest.raises(ModelError, match="not found"):
        build_detector(f"onnx:{tmp_path / 'none.onnx'}")
    with pytest.raises(ConfigError, match="no shipped detector model 'nothing'"):
        build_detector("onnx:nothing")


def test_colour_detector_is_built_by_name():
    import numpy as np

    from rapnet.perception.detect import ColourShapeDetector
    from rapnet.perception.registry import build_detector

    det = build_detector("colour")
    assert isinstance(det, ColourShapeDetector)
    img = np.zeros((60, 80, 3), np.uint8)
    img[20:30, 20:50] = (9, 26, 201)   # a bright red bar (BGR)
    found = det.detect(img)
    assert any(d.colour == "bright_red" for d in found)
