"""A detector that runs any box + class ONNX model on onnxruntime (no torch needed).

The I/O contract (what a model must look like to plug in)
---------------------------------------------------------

**Input**: one tensor ``(1, 3, H, W)`` float32. ``H`` and ``W`` are either fixed (the image
is letterboxed into them: scaled to fit, keeping its aspect, and padded with
``pad_value`` around it, as YOLO exports expect) or dynamic (the image keeps its size and
is padded at the bottom/right to a multiple of ``stride``). Pixel values are
``(value * input_scale - mean) / std`` per channel, channels in ``channel_order``.

**Output 0, detections**: ``(1, N, D)``, ``(1, D, N)`` (YOLOv8's transposed head) or
``(N, D)``, with ``D = 4 + C`` (or ``5 + C`` with ``objectness``, YOLOv5): per row the box
in input pixels, ``cx, cy, w, h`` (``box_format: cxcywh``) or ``x1, y1, x2, y2``
(``xyxy``), then the objectness if any, then ``C`` class scores (probabilities, or logits
with ``scores: logits``). A row's class is its best score (times the objectness).

**Optional masks**, either output (by name, or recognised by shape):

* ``masks`` ``(1, N, h, w)``: a soft mask per detection over the whole input (any
  resolution; bilinear to the input, thresholded at ``mask_threshold``);
* ``semantic`` ``(1, C + 1, h, w)``: per-pixel class probabilities (logits with
  ``scores: logits``: softmax here), channel 0 background; a detection's mask is the
  pixels of its box that are foreground (background probability below 0.5) and whose
  best class is the detection's. (On the shipped BrickNet this rule covered 53 % of a
  brick's pixels at 91 % precision on validation renders; plain argmax, 41 % at 92 %.)

**Metadata** (``metadata_props``, all optional; constructor keywords override them):
``classes`` (JSON list of labels, ``'bright_red/2x4'`` as
:func:`~rapnet.perception.types.class_name` writes them, or plain names), or
``names`` (an Ultralytics-style ``{0: 'a', ...}`` literal); ``box_format``,
``channel_order`` (``rgb`` or ``bgr``), ``input_scale``, ``mean``, ``std`` (JSON lists
of 3), ``pad_value``, ``stride``, ``scores``, ``objectness``.

``score_threshold``, ``nms_iou``, ``class_agnostic_nms``: the post-processing the model
recommends (used unless the caller gives its own).

Post-processing (this module, numpy): score threshold, class-aware NMS, at most
``max_detections``, boxes mapped back to the image and clipped; a box touching the image
border gets ``Status.CUT_BY_BORDER``.

>>> cfg = OnnxDetectorConfig(score_threshold=0.25, nms_iou=0.5)
>>> cfg.max_detections
100
"""

from __future__ import annotations

import ast
import json
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional

import cv2
import numpy as np

from rapnet.errors import ConfigError, ModelError, ShapeError
from rapnet.perception.types import Detection, Status, parse_class_name
from rapnet.roi import Box

__all__ = ["OnnxDetectorConfig", "ModelIO", "OnnxDetector", "nms", "letterbox"]


@dataclass(frozen=True)
class OnnxDetectorConfig:
    """Post-processing and runtime settings (the model's I/O is in :class:`ModelIO`).

    ``class_agnostic_nms``: boxes of different classes suppress each other too (one object
    per place, whatever its class). A model may recommend ``score_threshold``, ``nms_iou``
    and ``class_agnostic_nms`` in its metadata; they replace these defaults unless given.
    """

    score_threshold: float = 0.3
    nms_iou: float = 0.5
    class_agnostic_nms: bool = False
    max_detections: int = 100
    mask_threshold: float = 0.5
    threads: int = 1

    def __post_init__(self) -> None:
        for k in ("score_threshold", "nms_iou", "mask_threshold"):
            if not 0.0 <= float(getattr(self, k)) <= 1.0:
                raise ConfigError(f"onnx detector: {k} must be in [0, 1], got {getattr(self, k)!r}")
        if int(self.max_detections) < 1 or int(self.threads) < 0:
            raise ConfigError("onnx detector: need max_detections >= 1 and threads >= 0")


@dataclass(frozen=True)
class ModelIO:
    """How to feed a model and read its detections (see the module doc for the meaning)."""

    classes: tuple[str, ...] = ()
    box_format: str = "cxcywh"
    channel_order: str = "rgb"
    input_scale: float = 1.0 / 255.0
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    std: tuple[float, float, float] = (1.0, 1.0, 1.0)
    pad_value: float = 114.0
    stride: int = 32
    scores: str = "probabilities"
    objectness: bool = False

    def __post_init__(self) -> None:
        checks = {"box_format": ("cxcywh", "xyxy"), "channel_order": ("rgb", "bgr"),
                  "scores": ("probabilities", "logits")}
        for k, allowed in checks.items():
            if getattr(self, k) not in allowed:
                raise ConfigError(f"detector model {k} must be one of {allowed}, got {getattr(self, k)!r}")
        if len(self.mean) != 3 or len(self.std) != 3 or min(self.std) <= 0 or int(self.stride) < 1:
            raise ConfigError(f"detector model: mean/std need 3 values (std > 0) and stride >= 1, "
                              f"got mean={self.mean}, std={self.std}, stride={self.stride}")

    @classmethod
    def from_metadata(cls, meta: dict[str, str], **overrides) -> "ModelIO":
        """Read the keys of the contract from ONNX metadata; ``overrides`` (not None) win."""
        kw: dict = {}
        try:
            if "classes" in meta:
                kw["classes"] = tuple(str(c) for c in json.loads(meta["classes"]))
            elif "names" in meta:  # Ultralytics: "{0: 'person', 1: 'bicycle'}"
                names = ast.literal_eval(meta["names"])
                kw["classes"] = tuple(str(names[i]) for i in sorted(names))
            for k in ("box_format", "channel_order", "scores"):
                if k in meta:
                    kw[k] = meta[k].strip().lower()
            for k in ("input_scale", "pad_value"):
                if k in meta:
                    kw[k] = float(meta[k])
            for k in ("mean", "std"):
                if k in meta:
                    kw[k] = tuple(float(v) for v in json.loads(meta[k]))
            if "stride" in meta:
                kw["stride"] = int(meta["stride"])
            if "objectness" in meta:
                kw["objectness"] = meta["objectness"].strip().lower() in ("1", "true", "yes")
        except (ValueError, SyntaxError, TypeError, KeyError) as exc:
            raise ModelError(f"detector model metadata is malformed ({type(exc).__name__}: {exc})") from exc
        kw.update({k: (tuple(v) if isinstance(v, list) else v) for k, v in overrides.items() if v is not None})
        return cls(**kw)


def _recommended(meta: dict[str, str], path: Path) -> OnnxDetectorConfig:
    """The defaults with the post-processing a model's metadata recommends."""
    kw: dict = {}
    try:
        for k in ("score_threshold", "nms_iou"):
            if k in meta:
                kw[k] = float(meta[k])
        if "class_agnostic_nms" in meta:
            kw["class_agnostic_nms"] = meta["class_agnostic_nms"].strip().lower() in ("1", "true", "yes")
        return OnnxDetectorConfig(**kw)
    except (ValueError, ConfigError) as exc:
        raise ModelError(f"{path}: recommended post-processing in the metadata is malformed ({exc})") from exc


def letterbox(image: np.ndarray, size: tuple[int, int], pad_value: float) -> tuple[np.ndarray, float, int, int]:
    """Scale ``image`` to fit ``size`` (H, W) keeping its aspect, centred on ``pad_value``.

    Returns:
        (padded image, scale r, dx, dy): input pixel = image pixel * r + (dx, dy).
    """
    H, W = size
    h, w = image.shape[:2]
    r = min(H / h, W / w)
    nh, nw = max(1, int(round(h * r))), max(1, int(round(w * r)))
    out = np.full((H, W, image.shape[2]), pad_value, np.float32)
    dy, dx = (H - nh) // 2, (W - nw) // 2
    small = image if (nh, nw) == (h, w) else cv2.resize(image, (nw, nh), interpolation=cv2.INTER_AREA if r < 1 else cv2.INTER_LINEAR)
    out[dy:dy + nh, dx:dx + nw] = small
    return out, r, dx, dy


def nms(boxes: np.ndarray, scores: np.ndarray, iou: float, classes: Optional[np.ndarray] = None) -> np.ndarray:
    """Indices kept by greedy non-maximum suppression, best score first.

    Args:
        boxes: (N, 4) float x1, y1, x2, y2.
        scores: (N,) float.
        iou: a box is dropped when it overlaps a kept one by more than this.
        classes: (N,) int; boxes of different classes never suppress each other.
    """
    if len(boxes) == 0:
        return np.zeros(0, np.int64)
    b = boxes.astype(np.float64)
    if classes is not None:  # shift each class far apart: one pass does all classes
        b = b + (classes.astype(np.float64) * (b.max() - b.min() + 1.0))[:, None]
    area = np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)
    order = np.argsort(-scores, kind="stable")
    keep = []
    while order.size:
        i = order[0]
        keep.append(i)
        rest = order[1:]
        iw = np.clip(np.minimum(b[i, 2], b[rest, 2]) - np.maximum(b[i, 0], b[rest, 0]), 0, None)
        ih = np.clip(np.minimum(b[i, 3], b[rest, 3]) - np.maximum(b[i, 1], b[rest, 1]), 0, None)
        inter = iw * ih
        ov = inter / np.maximum(area[i] + area[rest] - inter, 1e-12)
        order = rest[ov <= iou]
    return np.asarray(keep, np.int64)


class OnnxDetector:
    """Bricks (or anything) from an ONNX detector that follows the module's contract.

    Args:
        path: the ``.onnx`` file.
        config: post-processing settings.
        **io: :class:`ModelIO` fields overriding the model's metadata (e.g. ``classes=``
            for a model without metadata, ``channel_order='bgr'``).

    Raises:
        ModelError: the file is missing, truncated or corrupt, has no classes, or its
            input/outputs do not have the contract's shapes.
    """

    def __init__(self, path: str | os.PathLike, config: Optional[OnnxDetectorConfig] = None, **params) -> None:
        import onnxruntime as ort

        cfg_keys, io_keys = set(OnnxDetectorConfig.__dataclass_fields__), set(ModelIO.__dataclass_fields__)
        unknown = sorted(set(params) - cfg_keys - io_keys)
        if unknown:
            raise ConfigError(f"onnx detector: unknown parameter(s) {unknown}; allowed: {sorted(cfg_keys | io_keys)}")
        given = {k: v for k, v in params.items() if k in cfg_keys and v is not None}
        io = {k: v for k, v in params.items() if k in io_keys}
        self.path, self.config = Path(path), replace(config or OnnxDetectorConfig(), **given)
        if not self.path.is_file():
            raise ModelError(f"detector model not found: {self.path}")
        opts = ort.SessionOptions()
        if self.config.threads:
            opts.intra_op_num_threads, opts.inter_op_num_threads = int(self.config.threads), 1
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        try:
            self.session = ort.InferenceSession(str(self.path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime's InvalidProtobuf / Fail / ...
            raise ModelError(f"{self.path}: onnxruntime cannot load it, the file is truncated or corrupt "
                             f"({type(exc).__name__}: {str(exc).splitlines()[0][:200]})") from exc
        self.metadata = dict(self.session.get_modelmeta().custom_metadata_map)
        if config is None:
            self.config = replace(_recommended(self.metadata, self.path), **given)
        self.io = ModelIO.from_metadata(self.metadata, **io)
        if not self.io.classes:
            raise ModelError(f"{self.path}: the model names no classes (metadata 'classes' or 'names'); "
                             f"pass classes=[...] to OnnxDetector")
        self._check_shapes()

    # -- the model's shapes ---------------------------------------------------------------------
    def _check_shapes(self) -> None:
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        if len(inputs) != 1:
            raise ModelError(f"{self.path}: a detector has one input (1, 3, H, W), this one has {len(inputs)}")
        shp = inputs[0].shape
        if len(shp) != 4 or shp[1] not in (3, "3") or (isinstance(shp[0], int) and shp[0] != 1):
            raise ModelError(f"{self.path}: input {inputs[0].name!r} has shape {shp}, the contract wants (1, 3, H, W)")
        self._input = inputs[0].name
        fixed = isinstance(shp[2], int) and isinstance(shp[3], int) and shp[2] > 0 and shp[3] > 0
        self.input_size: Optional[tuple[int, int]] = (int(shp[2]), int(shp[3])) if fixed else None
        self.row_width = 4 + int(self.io.objectness) + len(self.io.classes)
        det = outputs[0].shape
        static = [d for d in det[-2:] if isinstance(d, int)]
        if len(det) not in (2, 3) or (len(static) == 2 and self.row_width not in static):
            raise ModelError(f"{self.path}: output {outputs[0].name!r} has shape {det}; with "
                             f"{len(self.io.classes)} classes the contract wants (1, N, {self.row_width}) "
                             f"or (1, {self.row_width}, N)")
        self._mask_kind, self._mask_out = None, None
        for o in outputs[1:]:
            kind = o.name.lower() if o.name.lower() in ("masks", "semantic") else None
            if kind is None and len(o.shape) == 4 and o.shape[1] == len(self.io.classes) + 1:
                kind = "semantic"
            if kind is not None:
                if len(o.shape) != 4:
                    raise ModelError(f"{self.path}: output {o.name!r} has shape {o.shape}; masks are (1, N|C+1, h, w)")
                self._mask_kind, self._mask_out = kind, o.name
                break
        self._outputs = [outputs[0].name] + ([self._mask_out] if self._mask_out else [])

    # -- pre- and post-processing ---------------------------------------------------------------
    def preprocess(self, image: np.ndarray) -> tuple[np.ndarray, float, int, int]:
        """BGR (H, W, 3) or grey (H, W) uint8 -> ((1, 3, Hin, Win) float32, r, dx, dy)."""
        a = np.asarray(image)
        if a.ndim == 2:
            a = np.repeat(a[..., None], 3, axis=2)
        if a.ndim != 3 or a.shape[2] not in (3, 4) or a.size == 0:
            raise ShapeError(f"expected a BGR image (H, W, 3) or grey (H, W), got shape {a.shape}")
        a = a[..., :3]
        if self.io.channel_order == "rgb":
            a = a[..., ::-1]
        a = a.astype(np.float32)
        if self.input_size is not None:
            x, r, dx, dy = letterbox(a, self.input_size, self.io.pad_value)
        else:
            s, (h, w) = int(self.io.stride), a.shape[:2]
            x = np.full((-(-h // s) * s, -(-w // s) * s, 3), self.io.pad_value, np.float32)
            x[:h, :w] = a
            r, dx, dy = 1.0, 0, 0
        x = (x * np.float32(self.io.input_scale) - np.float32(self.io.mean)) / np.float32(self.io.std)
        return np.ascontiguousarray(x.transpose(2, 0, 1)[None]), r, dx, dy

    def _rows(self, out: np.ndarray) -> np.ndarray:
        a = np.asarray(out, np.float32)
        a = a[0] if a.ndim == 3 else a
        if a.ndim != 2 or self.row_width not in a.shape:
            raise ModelError(f"{self.path}: detections came out as {np.shape(out)}, expected rows of {self.row_width}")
        return a if a.shape[1] == self.row_width else a.T

    def _decode(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(boxes xyxy in input pixels, scores, classes, kept row indices) after threshold + NMS."""
        io, cfg = self.io, self.config
        cls = rows[:, 4 + int(io.objectness):]
        if io.scores == "logits":
            cls = 1.0 / (1.0 + np.exp(-cls))
        if io.objectness:
            obj = rows[:, 4:5] if io.scores == "probabilities" else 1.0 / (1.0 + np.exp(-rows[:, 4:5]))
            cls = cls * obj
        labels = np.argmax(cls, axis=1) if len(cls) else np.zeros(0, np.int64)
        scores = cls[np.arange(len(cls)), labels] if len(cls) else np.zeros(0, np.float32)
        b = rows[:, :4].astype(np.float64)
        if io.box_format == "cxcywh":
            b = np.stack([b[:, 0] - b[:, 2] / 2, b[:, 1] - b[:, 3] / 2, b[:, 0] + b[:, 2] / 2, b[:, 1] + b[:, 3] / 2], 1)
        ok = np.flatnonzero((scores >= cfg.score_threshold) & np.isfinite(b).all(1) & (b[:, 2] > b[:, 0]) & (b[:, 3] > b[:, 1]))
        keep = ok[nms(b[ok], scores[ok], cfg.nms_iou, None if cfg.class_agnostic_nms else labels[ok])][: cfg.max_detections]
        return b[keep], scores[keep], labels[keep], keep

    def _full_res(self, m: np.ndarray, shape: tuple[int, ...], r: float, dx: int, dy: int, nearest: bool) -> np.ndarray:
        """A map over the model input (any resolution) -> the image's (H, W) pixels."""
        Hin, Win = shape
        interp = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        m = cv2.resize(m, (Win, Hin), interpolation=interp)
        H, W = self._image_shape
        m = m[dy:dy + int(round(H * r)), dx:dx + int(round(W * r))]
        return cv2.resize(m, (W, H), interpolation=interp)

    def detect(self, image: np.ndarray, disparity: Optional[np.ndarray] = None) -> list[Detection]:
        """Detections in ``image`` (BGR uint8, H x W x 3), best score first; ``disparity`` is unused."""
        x, r, dx, dy = self.preprocess(image)
        self._image_shape = H, W = np.asarray(image).shape[:2]
        res = self.session.run(self._outputs, {self._input: x})
        boxes, scores, labels, keep = self._decode(self._rows(res[0]))
        boxes = (boxes - np.array([dx, dy, dx, dy])) / r
        labelmap = None
        if self._mask_kind == "semantic" and len(keep):
            sem = np.asarray(res[1], np.float32)[0]
            if self.io.scores == "logits":
                e = np.exp(sem - sem.max(0, keepdims=True))
                sem = e / e.sum(0, keepdims=True)
            label = np.where(sem[0] < 0.5, np.argmax(sem[1:], 0) + 1, 0).astype(np.uint8)
            labelmap = self._full_res(label, x.shape[2:], r, dx, dy, nearest=True)
        out = []
        for i, (b, s, c) in enumerate(zip(boxes, scores, labels)):
            x0, y0 = int(np.clip(np.floor(b[0]), 0, W - 1)), int(np.clip(np.floor(b[1]), 0, H - 1))
            x1, y1 = int(np.clip(np.ceil(b[2]), x0 + 1, W)), int(np.clip(np.ceil(b[3]), y0 + 1, H))
            box = Box(x0, y0, x1 - x0, y1 - y0)
            colour, size = parse_class_name(self.io.classes[int(c)])
            mask = None
            if self._mask_kind == "masks":
                soft = np.asarray(res[1], np.float32)[0, keep[i]]
                mask = self._full_res(soft, x.shape[2:], r, dx, dy, nearest=False) >= self.config.mask_threshold
            elif labelmap is not None:
                mask = labelmap == int(c) + 1
            if mask is not None:
                inside = np.zeros((H, W), bool)
                inside[y0:y1, x0:x1] = True
                mask &= inside
            cut = b[0] <= 0.5 or b[1] <= 0.5 or b[2] >= W - 0.5 or b[3] >= H - 0.5
            out.append(Detection(box, colour, size, float(s), mask,
                                 Status.CUT_BY_BORDER if cut else Status.OK,
                                 "the box touches the image border" if cut else ""))
        return out

    def with_config(self, **changes) -> "OnnxDetector":
        """This detector with other post-processing settings (shares the session)."""
        other = object.__new__(OnnxDetector)
        other.__dict__.update(self.__dict__)
        other.config = replace(self.config, **changes)
        return other

    def __repr__(self) -> str:
        return f"OnnxDetector({str(self.path)!r}, classes={len(self.io.classes)}, input={self.input_size or 'dynamic'})"
