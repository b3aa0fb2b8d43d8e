"""OnnxDetector on tiny hand-built ONNX graphs whose outputs are known."""

from __future__ import annotations

import json

import numpy as np
import pytest

onnx = pytest.importorskip("onnx")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402

from rapnet.errors import ConfigError, ModelError, ShapeError  # noqa: E402
from rapnet.perception.onnx_detector import ModelIO, OnnxDetector, OnnxDetectorConfig, letterbox, nms  # noqa: E402
from rapnet.perception.types import Status  # noqa: E402

CLASSES = ["red/2x4", "green/?", "blue/?"]


def _save(tmp_path, nodes, inputs, outputs, inits=(), meta=None, name="m.onnx"):
    g = helper.make_graph(nodes, "t", inputs, outputs, initializer=list(inits))
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)])
    m.ir_version = 8
    for k, v in (meta or {}).items():
        p = m.metadata_props.add()
        p.key, p.value = k, v
    onnx.checker.check_model(m)
    path = tmp_path / name
    onnx.save(m, str(path))
    return path


def _colour_model(tmp_path, h=32, w=32, box=(16.0, 16.0, 8.0, 8.0), meta=None, name="m.onnx"):
    """One row: a fixed box, class scores = the mean of each input channel (R, G, B)."""
    x = helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, h, w])
    y = helper.make_tensor_value_info("detections", TensorProto.FLOAT, [1, 1, 7])
    nodes = [
        helper.make_node("ReduceMean", ["images"], ["m"], axes=[2, 3], keepdims=0),   # (1, 3)
        helper.make_node("Unsqueeze", ["m", "ax1"], ["m3"]),                      # (1, 1, 3)
        helper.make_node("Concat", ["box", "m3"], ["detections"], axis=2),
    ]
    inits = [numpy_helper.from_array(np.array([1], np.int64), "ax1"),
             numpy_helper.from_array(np.array(box, np.float32).reshape(1, 1, 4), "box")]
    meta = {"classes": json.dumps(CLASSES), **(meta or {})}
    return _save(tmp_path, nodes, [x], [y], inits, meta, name)


def _const_model(tmp_path, rows, transposed=False, extra=None, meta=None, dynamic=True, name="c.onnx"):
    """Detections = constant rows (N, 4 + C) (+ optional constant second output); the
    input only feeds a zero so the graph uses it."""
    rows = np.asarray(rows, np.float32)[None]
    if transposed:
        rows = rows.transpose(0, 2, 1)
    hw = ["H", "W"] if dynamic else [48, 64]
    x = helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3] + hw)
    nodes = [helper.make_node("ReduceMean", ["images"], ["z0"], keepdims=0),
             helper.make_node("Mul", ["z0", "zero"], ["z"]),
             helper.make_node("Add", ["rows", "z"], ["detections"])]
    inits = [numpy_helper.from_array(rows, "rows"), numpy_helper.from_array(np.zeros((), np.float32), "zero")]
    outs = [helper.make_tensor_value_info("detections", TensorProto.FLOAT, list(rows.shape))]
    if extra is not None:
        ename, arr = extra
        nodes.append(helper.make_node("Identity", [ename + "_c"], [ename]))
        inits.append(numpy_helper.from_array(np.asarray(arr, np.float32), ename + "_c"))
        outs.append(helper.make_tensor_value_info(ename, TensorProto.FLOAT, list(np.shape(arr))))
    return _save(tmp_path, nodes, [x], outs, inits, {"classes": json.dumps(CLASSES), **(meta or {})}, name)


def test_channel_order_scale_and_letterbox_known_answer(tmp_path):
    det = OnnxDetector(_colour_model(tmp_path), OnnxDetectorConfig(score_threshold=0.5))
    img = np.zeros((32, 64, 3), np.uint8)
    img[..., 2] = 255                                    # pure red in BGR
    # letterbox 64x32 -> 32x32: r = 0.5, dy = 8, but the padding (114) dilutes the means:
    # rows 8..24 are red, the rest grey 114 -> mean R = (16*255 + 16*114)/32/255
    d = det.detect(img)
    assert len(d) == 1
    assert (d[0].colour, d[0].size) == ("red", "2x4")
    assert d[0].score == pytest.approx((16 * 255 + 16 * 114) / 32 / 255, abs=1e-4)
    # model box cx=16, cy=16, w=h=8 -> input x 12..20, y 12..20 -> image x 24..40, y 8..24
    b = d[0].box
    assert (b.x, b.y, b.w, b.h) == (24, 8, 16, 16)
    assert d[0].status == Status.OK and d[0].mask is None


def test_bgr_order_from_metadata_flips_the_class(tmp_path):
    det = OnnxDetector(_colour_model(tmp_path, meta={"channel_order": "bgr", "pad_value": "0"}))
    img = np.zeros((32, 32, 3), np.uint8)
    img[..., 0] = 200                                    # blue in BGR: channel 0 of a BGR model
    d = det.detect(img)
    assert [x.colour for x in d] == ["red"]              # the model's channel 0 is class 0
    assert d[0].score == pytest.approx(200 / 255, abs=1e-5)


def test_threshold_class_aware_nms_and_transposed_layout(tmp_path):
    rows = [[20, 20, 10, 10, 0.9, 0.0, 0.0],   # red
            [21, 20, 10, 10, 0.8, 0.0, 0.0],   # red, overlaps the first: suppressed
            [21, 21, 10, 10, 0.0, 0.7, 0.0],   # green on the same spot: kept (other class)
            [50, 30, 6, 6, 0.0, 0.0, 0.2],     # below the threshold
            [50, 30, 6, 6, 0.0, 0.0, 0.6]]     # blue elsewhere
    for transposed in (False, True):
        det = OnnxDetector(_const_model(tmp_path, rows, transposed, name=f"t{transposed}.onnx"),
                           OnnxDetectorConfig(score_threshold=0.3, nms_iou=0.5))
        d = det.detect(np.zeros((48, 64, 3), np.uint8))
        assert [(x.colour, round(x.score, 3)) for x in d] == [("red", 0.9), ("green", 0.7), ("blue", 0.6)]
        assert (d[2].box.x, d[2].box.y, d[2].box.w, d[2].box.h) == (47, 27, 6, 6)
    assert len(det.with_config(nms_iou=0.95).detect(np.zeros((48, 64, 3), np.uint8))) == 4
    assert len(det.with_config(max_detections=1).detect(np.zeros((48, 64, 3), np.uint8))) == 1


def test_yolov5_objectness_logits_xyxy(tmp_path):
    logit = lambda p: float(np.log(p / (1 - p)))  # noqa: E731
    rows = [[10, 10, 20, 30, logit(0.5), logit(0.1), logit(0.9), logit(0.2)]]
    det = OnnxDetector(_const_model(tmp_path, rows, meta={"objectness": "true", "scores": "logits",
                                                           "box_format": "xyxy"}),
                       OnnxDetectorConfig(score_threshold=0.3))
    d = det.detect(np.zeros((48, 64, 3), np.uint8))
    assert [x.colour for x in d] == ["green"] and d[0].score == pytest.approx(0.45, abs=1e-5)
    assert (d[0].box.x, d[0].box.y, d[0].box.w, d[0].box.h) == (10, 10, 10, 20)


def test_border_box_is_flagged_and_clipped(tmp_path):
    det = OnnxDetector(_const_model(tmp_path, [[2, 20, 10, 10, 0.9, 0, 0]]))
    d = det.detect(np.zeros((48, 64, 3), np.uint8))
    assert d[0].status == Status.CUT_BY_BORDER and d[0].box.x == 0 and d[0].box.w == 7


def test_per_detection_masks(tmp_path):
    masks = np.zeros((1, 2, 12, 16), np.float32)       # quarter resolution of the 48x64 input
    masks[0, 0, 2:6, 2:6] = 1.0                          # rows 8..24, cols 8..24 at full size
    masks[0, 1, :, :] = 1.0
    rows = [[16, 16, 16, 16, 0.9, 0, 0], [50, 30, 8, 8, 0, 0.8, 0]]
    det = OnnxDetector(_const_model(tmp_path, rows, extra=("masks", masks), meta={"stride": "16"}))
    d = det.detect(np.zeros((48, 64, 3), np.uint8))
    assert d[0].mask.shape == (48, 64) and d[0].mask.dtype == bool
    ys, xs = np.nonzero(d[0].mask)
    assert (ys.min(), ys.max(), xs.min(), xs.max()) == (8, 23, 8, 23)
    assert d[1].mask.sum() == 64                         # all-ones mask cut to its 8x8 box


def test_semantic_masks(tmp_path):
    sem = np.zeros((1, 4, 12, 16), np.float32)
    sem[0, 0] = 1.0                                      # background everywhere ...
    sem[0, 0, 3:5, 3:6] = 0.4                            # ... but a green patch: rows 12..20, cols 12..24
    sem[0, 2, 3:5, 3:6] = 0.35                           # (background is the best channel, yet below 0.5)
    sem[0, 1, 3:5, 3:6] = 0.25
    sem[0, 0, 5, 3:6] = 0.3
    sem[0, 1, 5, 3:6] = 0.6                              # a red row below it: not the detection's colour
    rows = [[18, 16, 16, 16, 0, 0.9, 0]]
    det = OnnxDetector(_const_model(tmp_path, rows, extra=("semantic", sem), meta={"stride": "16"}))
    d = det.detect(np.zeros((48, 64, 3), np.uint8))
    ys, xs = np.nonzero(d[0].mask)
    assert d[0].colour == "green"
    assert (ys.min(), ys.max() + 1, xs.min(), xs.max() + 1) == (12, 20, 12, 24)


def test_errors(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        OnnxDetector(tmp_path / "none.onnx")
    good = _colour_model(tmp_path)
    bad = tmp_path / "trunc.onnx"
    bad.write_bytes(good.read_bytes()[:40])
    with pytest.raises(ModelError, match="truncated or corrupt"):
        OnnxDetector(bad)
    with pytest.raises(ModelError, match="contract wants"):   # 2 classes: rows should be 6 wide
        OnnxDetector(good, classes=["a", "b"])
    grey = helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 1, 8, 8])
    out = helper.make_tensor_value_info("o", TensorProto.FLOAT, [1, 1, 8, 8])
    p = _save(tmp_path, [helper.make_node("Identity", ["images"], ["o"])], [grey], [out],
              meta={"classes": "[\"a\"]"}, name="grey.onnx")
    with pytest.raises(ModelError, match=r"\(1, 3, H, W\)"):
        OnnxDetector(p)
    nocls = _save(tmp_path, [helper.make_node("Identity", ["images"], ["o"])],
                  [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, 8, 8])],
                  [helper.make_tensor_value_info("o", TensorProto.FLOAT, [1, 3, 8, 8])], name="nocls.onnx")
    with pytest.raises(ModelError, match="names no classes"):
        OnnxDetector(nocls)
    with pytest.raises(ModelError, match="malformed"):
        OnnxDetector(_colour_model(tmp_path, meta={"classes": "not json"}, name="badmeta.onnx"))
    det = OnnxDetector(good)
    with pytest.raises(ShapeError, match="BGR image"):
        det.detect(np.zeros((4, 4, 2), np.uint8))
    with pytest.raises(ConfigError, match="score_threshold"):
        OnnxDetectorConfig(score_threshold=1.5)
    with pytest.raises(ConfigError, match="box_format"):
        ModelIO(box_format="xywh")


def test_ultralytics_names_metadata():
    io = ModelIO.from_metadata({"names": "{0: 'brick', 1: 'tray'}", "stride": "16"})
    assert io.classes == ("brick", "tray") and io.stride == 16


def test_nms_and_letterbox_units():
    b = np.array([[0, 0, 10, 10], [1, 0, 11, 10], [20, 20, 30, 30]], float)
    assert nms(b, np.array([0.5, 0.9, 0.1]), 0.5).tolist() == [1, 2]
    assert nms(b, np.array([0.5, 0.9, 0.1]), 0.5, np.array([0, 1, 0])).tolist() == [1, 0, 2]
    out, r, dx, dy = letterbox(np.zeros((10, 40, 3), np.float32), (20, 20), 7.0)
    assert (r, dx, dy) == (0.5, 0, 7) and out[0, 0, 0] == 7.0 and out[7, 0, 0] == 0.0


def test_class_agnostic_nms_and_recommended_settings(tmp_path):
    rows = [[20, 20, 10, 10, 0.9, 0.0, 0.0], [21, 21, 10, 10, 0.0, 0.7, 0.0], [50, 30, 6, 6, 0.0, 0.0, 0.6]]
    path = _const_model(tmp_path, rows, meta={"score_threshold": "0.65", "class_agnostic_nms": "true"})
    det = OnnxDetector(path)
    assert det.config.score_threshold == 0.65 and det.config.class_agnostic_nms
    assert [d.colour for d in det.detect(np.zeros((48, 64, 3), np.uint8))] == ["red"]
    low = OnnxDetector(path, score_threshold=0.1)             # the caller's value wins
    assert [d.colour for d in low.detect(np.zeros((48, 64, 3), np.uint8))] == ["red", "blue"]
    aware = OnnxDetector(path, OnnxDetectorConfig(score_threshold=0.1))   # an explicit config ignores the metadata
    assert [d.colour for d in aware.detect(np.zeros((48, 64, 3), np.uint8))] == ["red", "green", "blue"]
    with pytest.raises(ConfigError, match="unknown parameter"):
        OnnxDetector(path, thresh=0.2)
    bad = _const_model(tmp_path, rows, meta={"nms_iou": "2"}, name="bad.onnx")
    with pytest.raises(ModelError, match="recommended post-processing"):
        OnnxDetector(bad)
