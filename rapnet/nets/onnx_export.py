"""Export the Luo feature tower to ONNX and check it against torch.

The exported graph is the full-image tower (:meth:`LuoNet.forward`): input ``image``
(B, Cin, H, W) float32, already normalised per image (:func:`rapnet.nets.luo.prepare_image`;
the runtime twin is :func:`rapnet.runtime.session.normalize_image`), output ``features``
(B, C, H, W). Batch, height and width are dynamic. The correlation over disparities is not
in the graph: it runs after the tower in :func:`rapnet.runtime.correlation.correlation_cost`
(one fused numba pass), which was faster on this CPU than the same products inside
onnxruntime (:func:`export_graph_correlation` writes that graph; ``rapnet bench --suite
speed`` times both, figures in docs/performance.md).

Exporter: the classic TorchScript exporter (``torch.onnx.export(dynamo=False)``). It
writes weights inline (one self-contained file, about 0.1 MB for luo9n) and folds batch
norm into the convolutions; the dynamo exporter needs onnxscript and writes external data
unless told otherwise, for no gain on a 4-9 layer conv stack.

The file carries ``metadata_props``: ``rapnet_format`` (this module's version),
``preset`` (the :class:`LuoPreset` as JSON), ``receptive_field``, ``channels``,
``in_channels``, ``normalization`` and ``info`` (the training summary of the checkpoint
as JSON), and ``variant`` (``fp32``, ``fp16`` or ``int8``).
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from pathlib import Path
from typing import Iterable, Optional, Sequence

import numpy as np
import torch

from rapnet.errors import ModelError
from rapnet.io.atomic import atomic_path
from rapnet.nets.luo import LuoNet, prepare_image

__all__ = ["FORMAT", "NORMALIZATION", "export_onnx", "verify_onnx", "make_fp16", "make_int8",
           "verification_images", "model_metadata", "variant_table", "export_checkpoint"]

FORMAT = "rapnet-luo-features/1"
NORMALIZATION = "per-image zero mean, unit std (grey = 0.114 B + 0.587 G + 0.299 R), zero padding R//2"
DEFAULT_TOL = 1e-4


def _set_metadata(model, meta: dict[str, str]) -> None:
    del model.metadata_props[:]
    for k, v in meta.items():
        p = model.metadata_props.add()
        p.key, p.value = k, str(v)


def model_metadata(net: LuoNet, info: Optional[dict] = None, variant: str = "fp32") -> dict[str, str]:
    """The ``metadata_props`` written with a model of ``net``."""
    pr = net.preset
    return {
        "rapnet_format": FORMAT, "preset": json.dumps(pr.to_dict()), "preset_name": pr.name,
        "receptive_field": str(pr.receptive_field), "channels": str(pr.channels),
        "in_channels": str(pr.in_channels), "normalization": NORMALIZATION,
        "info": json.dumps(info if info is not None else getattr(net, "info", {}) or {}),
        "variant": variant,
    }


def _save(model, path: str | os.PathLike) -> Path:
    import onnx

    with atomic_path(path) as tmp:
        onnx.save_model(model, str(tmp), save_as_external_data=False)
    return Path(path)


def export_onnx(net: LuoNet, path: str | os.PathLike, info: Optional[dict] = None,
                opset: int = 17) -> Path:
    """Write ``net``'s tower as one self-contained ONNX file (atomically).

    Args:
        net: the network (exported in eval mode; its batch norm folds into the convs).
        path: output ``.onnx`` file.
        info: training summary for the metadata (default: ``net.info`` when loaded from a file).
        opset: ONNX opset.

    Returns:
        The path written.
    """
    import onnx

    net = net.eval()
    r = net.preset.receptive_field
    x = torch.zeros(1, net.preset.in_channels, r + 7, r + 11)
    axes = {0: "batch", 2: "height", 3: "width"}
    with tempfile.TemporaryDirectory() as tmpdir:
        raw = Path(tmpdir) / "raw.onnx"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(net, (x,), str(raw), dynamo=False, input_names=["image"],
                              output_names=["features"], opset_version=opset,
                              dynamic_axes={"image": axes, "features": axes}, do_constant_folding=True)
        model = onnx.load(str(raw))
    _set_metadata(model, model_metadata(net, info))
    model.doc_string = f"rapnet Luo feature tower {net.preset.name}: image (B,{net.preset.in_channels},H,W) -> features (B,{net.preset.channels},H,W)"
    onnx.checker.check_model(model)
    return _save(model, path)


def verification_images(data_root: Optional[str | os.PathLike] = None, limit: int = 2,
                seed: int = 0) -> list[tuple[str, np.ndarray]]:
    """Images to verify an export on: random ones of odd sizes, and up to ``limit`` real
    left views from ``data_root`` (a folder of Middlebury-style scenes), if it exists."""
    rng = np.random.default_rng(seed)
    out = [(f"random {h}x{w}", rng.integers(0, 256, (h, w), dtype=np.uint8))
           for h, w in ((23, 37), (64, 96), (101, 57))]
    if data_root is not None and Path(data_root).is_dir():
        from rapnet.io.images import read_image

        lefts = sorted(Path(data_root).rglob("left.png"))[:limit]
        out += [(str(p.relative_to(data_root)), read_image(p)) for p in lefts]
    return out


def _session(path: str | os.PathLike):
    import onnxruntime as ort

    try:
        return ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own Fail/InvalidProtobuf types
        raise ModelError(f"{path}: onnxruntime cannot load the model ({exc})") from exc


@torch.no_grad()
def verify_onnx(net: LuoNet, path: str | os.PathLike, images: Iterable[tuple[str, np.ndarray]],
                tol: float = DEFAULT_TOL, raise_on_fail: bool = True) -> list[dict]:
    """Compare the ONNX model's features with torch's on each image.

    Args:
        net: the torch network the model was exported from.
        path: the ONNX file.
        images: (name, image) pairs, images as numpy (H, W[, 3]).
        tol: allowed max absolute difference of features.
        raise_on_fail: raise ModelError when any image exceeds ``tol``.

    Returns:
        One dict per image: name, shape, max_abs_diff, max_abs_feature.

    Raises:
        ModelError: a difference beyond ``tol`` (the message lists the worst image).
    """
    sess = _session(path)
    name = sess.get_inputs()[0].name
    rows = []
    for label, img in images:
        x = prepare_image(img, net.preset.in_channels)
        ref = net.eval()(x).numpy()
        got = sess.run(None, {name: x.numpy()})[0].astype(np.float32)
        if got.shape != ref.shape:
            raise ModelError(f"{path}: features of {label} have shape {got.shape}, torch gives {ref.shape}")
        rows.append({"name": label, "shape": tuple(img.shape[:2]),
                     "max_abs_diff": float(np.abs(got - ref).max()),
                     "max_abs_feature": float(np.abs(ref).max())})
    worst = max(rows, key=lambda r: r["max_abs_diff"]) if rows else None
    if raise_on_fail and worst is not None and not worst["max_abs_diff"] <= tol:
        raise ModelError(
            f"{path}: ONNX features differ from torch by {worst['max_abs_diff']:.3g} on "
            f"{worst['name']} {worst['shape']} (allowed {tol:g}); the export is wrong"
        )
    return rows


def _with_variant(model, variant: str):
    meta = {p.key: p.value for p in model.metadata_props}
    meta["variant"] = variant
    _set_metadata(model, meta)
    return model


def make_fp16(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """An fp16-weights copy of a model (inputs and outputs stay float32)."""
    import onnx
    from onnxruntime.transformers.float16 import convert_float_to_float16

    model = onnx.load(str(src))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        half = convert_float_to_float16(model, keep_io_types=True)
    return _save(_with_variant(half, "fp16"), dst)


class _Reader:
    """Calibration data for static quantisation: normalised images as model inputs."""

    def __init__(self, name: str, images: Sequence[np.ndarray], in_channels: int):
        from rapnet.runtime.session import normalize_image

        self._it = iter([{name: normalize_image(im, in_channels)} for im in images])

    def get_next(self):
        return next(self._it, None)


def make_int8(src: str | os.PathLike, dst: str | os.PathLike, calibration: Sequence[np.ndarray],
              in_channels: int = 1) -> Path:
    """A statically quantised (QDQ, int8 weights and activations) copy of a model.

    Args:
        calibration: images whose activations set the quantisation ranges.
    """
    import onnx
    from onnxruntime.quantization import QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    with tempfile.TemporaryDirectory() as tmpdir:
        pre, out = Path(tmpdir) / "pre.onnx", Path(tmpdir) / "q.onnx"
        quant_pre_process(str(src), str(pre), skip_symbolic_shape=True)
        name = onnx.load(str(pre)).graph.input[0].name
        quantize_static(str(pre), str(out), _Reader(name, calibration, in_channels),
                        quant_format=QuantFormat.QDQ, activation_type=QuantType.QUInt8,
                        weight_type=QuantType.QInt8, per_channel=True)
        model = onnx.load(str(out))
    meta = {p.key: p.value for p in onnx.load(str(src)).metadata_props}
    _set_metadata(model, meta)
    return _save(_with_variant(model, "int8"), dst)


def _time_sessions(paths: dict[str, str | os.PathLike], x: np.ndarray, threads: Optional[int],
                   repeat: int = 5) -> dict[str, tuple[float, float]]:
    """label -> (best, median) seconds of one forward pass, variants interleaved per repeat."""
    import statistics
    import time

    import onnxruntime as ort

    sessions = {}
    for label, path in paths.items():
        opts = ort.SessionOptions()
        if threads:
            opts.intra_op_num_threads = int(threads)
        sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        feed = {sess.get_inputs()[0].name: x}
        sess.run(None, feed)
        sessions[label] = (sess, feed)
    times: dict[str, list[float]] = {k: [] for k in sessions}
    for _ in range(repeat):
        for label, (sess, feed) in sessions.items():
            t0 = time.perf_counter()
            sess.run(None, feed)
            times[label].append(time.perf_counter() - t0)
    return {k: (min(v), statistics.median(v)) for k, v in times.items()}


@torch.no_grad()
def variant_table(net: LuoNet, variants: dict[str, str | os.PathLike], image: np.ndarray,
                  threads: Optional[int] = 2) -> list[dict]:
    """Speed and accuracy of model variants on one image.

    Args:
        net: the torch reference.
        variants: label -> ONNX file (e.g. fp32, fp16, int8).
        image: (H, W[, 3]) image, e.g. a real left view resized to 640x480.
        threads: onnxruntime threads.

    Returns:
        One dict per variant: variant, seconds and median_s (best and median of 5
        interleaved runs), max_abs_diff and rel_diff of features
        (max |diff| / max |feature|), wta_agree (fraction of pixels whose best of 64
        disparities against the image itself shifted by 5 px agrees with torch's).
    """
    x = prepare_image(image, net.preset.in_channels)
    ref = net(x).numpy()
    rows = []
    times = _time_sessions(variants, x.numpy(), threads)
    for label, path in variants.items():
        sess = _session(path)
        got = sess.run(None, {sess.get_inputs()[0].name: x.numpy()})[0]
        d = float(np.abs(got - ref).max())
        rows.append({"variant": label, "seconds": times[label][0], "median_s": times[label][1],
                     "max_abs_diff": d, "rel_diff": d / max(float(np.abs(ref).max()), 1e-12),
                     "wta_agree": _wta_agreement(ref[0], got[0])})
    return rows


def _wta_agreement(ref: np.ndarray, got: np.ndarray, shift: int = 5, ndisp: int = 64) -> float:
    """Fraction of pixels whose WTA disparity (features vs the same features shifted) agrees."""
    from rapnet.runtime.correlation import correlation_cost

    fr_ref = np.ascontiguousarray(np.roll(ref, -shift, axis=2))
    fr_got = np.ascontiguousarray(np.roll(got, -shift, axis=2))
    a = correlation_cost(ref, fr_ref, 0, ndisp, output="neg_score").argmin(axis=2)
    b = correlation_cost(got, fr_got, 0, ndisp, output="neg_score").argmin(axis=2)
    return float((a == b)[:, ndisp:].mean())


def export_checkpoint(checkpoint: str | os.PathLike, out: str | os.PathLike,
                      data_root: Optional[str | os.PathLike] = None, tol: float = DEFAULT_TOL,
                      fp16: bool = False, int8: bool = False) -> dict:
    """Export a weights file or training checkpoint, verify it, optionally add variants.

    Args:
        checkpoint: ``.safetensors`` weights or ``.pt`` training checkpoint.
        out: the fp32 ``.onnx`` file; variants go beside it as ``<stem>.fp16.onnx`` and
            ``<stem>.int8.onnx``.
        data_root: real scenes to verify on (and calibrate int8 with), if present.
        tol: allowed max abs difference of fp32 features against torch.
        fp16, int8: also write those variants (not held to ``tol``; see the table).

    Returns:
        ``{"model", "preset", "verify" (rows of verify_onnx), "variants" (label -> path),
        "table" (rows of variant_table, when variants were made)}``.

    Raises:
        ModelError: unreadable checkpoint, or fp32 features beyond ``tol``.
    """
    import cv2

    from rapnet.nets.weights import load_weights

    net = load_weights(checkpoint)
    out = Path(out)
    export_onnx(net, out, info=getattr(net, "info", {}) or {})
    images = verification_images(data_root)
    report = {"model": str(out), "preset": net.preset.name, "verify": verify_onnx(net, out, images, tol),
              "variants": {"fp32": str(out)}}
    real = [im for name, im in images if not name.startswith("random")]
    if fp16:
        report["variants"]["fp16"] = str(make_fp16(out, out.with_suffix(".fp16.onnx")))
    if int8:
        calib = real or [im for _, im in images]
        report["variants"]["int8"] = str(make_int8(out, out.with_suffix(".int8.onnx"), calib,
                                                   net.preset.in_channels))
    if fp16 or int8:
        base = real[0] if real else images[-1][1]
        big = cv2.resize(base, (640, 480), interpolation=cv2.INTER_LINEAR)
        report["table"] = variant_table(net, report["variants"], big)
    return report


class _GraphCorrelation(torch.nn.Module):
    """Correlation and -log softmax as ONNX operators (for measurement against numpy)."""

    def __init__(self, ndisp: int, block: int = 64):
        super().__init__()
        self.ndisp, self.block = ndisp, block

    def forward(self, fl: torch.Tensor, fr: torch.Tensor) -> torch.Tensor:
        from rapnet.nets.correlation import correlate_strip

        strip = torch.nn.functional.pad(fr, (self.ndisp - 1, 0))
        return -torch.log_softmax(correlate_strip(fl, strip, self.ndisp, self.block), dim=-1)


def export_graph_correlation(path: str | os.PathLike, channels: int, height: int, width: int,
                             ndisp: int, block: int = 64) -> Path:
    """The correlation over ``[0, ndisp)`` inside an ONNX graph, for fixed sizes.

    Only for measuring the in-graph alternative (:mod:`rapnet.bench.speed`): the column
    blocks unroll at export time, so height and width are fixed; the runtime uses
    :func:`rapnet.runtime.correlation.correlation_cost`.
    """
    fl = torch.zeros(1, channels, height, width)
    with tempfile.TemporaryDirectory() as tmpdir:
        raw = Path(tmpdir) / "corr.onnx"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(_GraphCorrelation(ndisp, block), (fl, fl), str(raw), dynamo=False,
                              input_names=["fl", "fr"], output_names=["cost"], opset_version=17)
        import onnx

        return _save(onnx.load(str(raw)), path)
