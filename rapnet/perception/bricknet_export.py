"""Export a trained BrickNet to ONNX in the detector contract, and check it against torch.

The file (one self-contained ``.onnx``, classic TorchScript exporter, batch norm folded)
has input ``images`` (1, 3, H, W) RGB in [0, 1] with H, W dynamic multiples of 16, and
outputs ``detections`` (1, k, 4 + C) and ``semantic`` (1, C + 1, H/4, W/4), as
:mod:`rapnet.perception.onnx_detector` reads them; its metadata names the classes
(``'bright_red/?'``: colour only), the pre-processing (``channel_order: rgb``,
``input_scale: 1/255``, ``stride: 16``, ``pad_value: 0``), ``rapnet_format``
(``rapnet-detector/1``) and the training summary (``info``).
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from pathlib import Path
from typing import Iterable, Optional

import numpy as np
import torch

from rapnet.errors import ModelError
from rapnet.io.atomic import atomic_path
from rapnet.perception.bricknet import STRIDE_IN, BrickNet, BrickNetExport
from rapnet.perception.types import class_name

__all__ = ["FORMAT", "detector_metadata", "export_bricknet", "verify_bricknet", "set_metadata", "choose_threshold"]

FORMAT = "rapnet-detector/1"


def detector_metadata(net: BrickNet, info: Optional[dict] = None, k: int = 100) -> dict[str, str]:
    """The ``metadata_props`` of an exported BrickNet."""
    return {"rapnet_format": FORMAT, "model": net.cfg.name, "preset": json.dumps(net.cfg.to_dict()),
            "classes": json.dumps([class_name(c, None) for c in net.cfg.classes]), "box_format": "cxcywh",
            "channel_order": "rgb", "input_scale": repr(1.0 / 255.0), "mean": "[0, 0, 0]", "std": "[1, 1, 1]",
            "pad_value": "0", "stride": str(STRIDE_IN), "scores": "probabilities", "max_rows": str(k),
            "info": json.dumps(info or {})}


def export_bricknet(net: BrickNet, path: str | os.PathLike, info: Optional[dict] = None, k: int = 100,
                    opset: int = 17) -> Path:
    """Write ``net`` (with its peak decoding, ``k`` rows) as one ONNX file, atomically."""
    import onnx

    wrapper = BrickNetExport(net.eval(), k).eval()
    x = torch.rand(1, 3, 96, 128)
    axes = {2: "height", 3: "width"}
    with tempfile.TemporaryDirectory() as tmpdir:
        raw = Path(tmpdir) / "raw.onnx"
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")
            torch.onnx.export(wrapper, (x,), str(raw), dynamo=False, input_names=["images"],
                              output_names=["detections", "semantic"], opset_version=opset,
                              dynamic_axes={"images": axes, "semantic": {2: "h4", 3: "w4"}},
                              do_constant_folding=True)
        model = onnx.load(str(raw))
    del model.metadata_props[:]
    for key, v in detector_metadata(net, info, k).items():
        p = model.metadata_props.add()
        p.key, p.value = key, v
    model.doc_string = (f"rapnet BrickNet: images (1,3,H,W) RGB in [0,1] -> detections (1,{k},4+{len(net.cfg.classes)}) "
                        f"cx,cy,w,h + class scores; semantic (1,{len(net.cfg.classes) + 1},H/4,W/4)")
    onnx.checker.check_model(model)
    with atomic_path(path) as tmp:
        onnx.save_model(model, str(tmp), save_as_external_data=False)
    return Path(path)


def _match_rows(ref: np.ndarray, got: np.ndarray, min_score: float) -> tuple[int, int, float]:
    """(rows of ``ref`` scoring >= min_score, how many ``got`` has at the same place, max diff)."""
    r = ref[0][ref[0][:, 4:].max(1) >= min_score]
    g = got[0]
    found, diff = 0, 0.0
    for row in r:
        d = np.abs(g[:, :2] - row[:2]).max(1)
        j = int(np.argmin(d))
        if d[j] < 0.05:
            found += 1
            diff = max(diff, float(np.abs(g[j] - row).max()))
    return len(r), found, diff


@torch.no_grad()
def verify_bricknet(net: BrickNet, path: str | os.PathLike, images: Iterable[tuple[str, np.ndarray]],
                    tol: float = 1e-3, min_score: float = 0.2, k: int = 100) -> list[dict]:
    """Compare the ONNX outputs with torch's on each (name, RGB float (1, 3, H, W)) input.

    Every torch row whose best score is at least ``min_score`` must have an ONNX row at
    the same centre (rows of lower scores can tie and come out in any order, and a plateau
    of equal scores may peak in another cell). Raises ModelError when one is missing or
    any matched value or semantic probability differs by more than ``tol``.
    """
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    wrapper = BrickNetExport(net.eval(), k).eval()
    report = []
    for name, x in images:
        det_t, sem_t = (t.numpy() for t in wrapper(torch.from_numpy(x)))
        det_o, sem_o = sess.run(["detections", "semantic"], {"images": x})
        n, found, diff = _match_rows(det_t, det_o, min_score)
        if found < n:
            raise ModelError(f"{path}: on {name} torch finds {n} peaks scoring >= {min_score}, the ONNX model "
                             f"only {found} of them")
        diff = max(diff, float(np.abs(sem_t - sem_o).max()))
        report.append({"name": name, "shape": list(x.shape[2:]), "peaks": n, "max_abs_diff": diff})
        if not diff <= tol:
            raise ModelError(f"{path}: on {name} the ONNX outputs differ from torch by {diff:.3g} (> {tol})")
    return report


def set_metadata(path: str | os.PathLike, **values) -> None:
    """Add or replace ``metadata_props`` of an ONNX file (rewritten atomically)."""
    import onnx

    model = onnx.load(str(path))
    meta = {p.key: p.value for p in model.metadata_props}
    meta.update({k: str(v) for k, v in values.items()})
    del model.metadata_props[:]
    for key, v in meta.items():
        p = model.metadata_props.add()
        p.key, p.value = key, v
    with atomic_path(path) as tmp:
        onnx.save_model(model, str(tmp), save_as_external_data=False)


def choose_threshold(detector, samples, thresholds=(0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5)) -> tuple[float, list[dict]]:
    """The score threshold of best F1 (class-agnostic boxes) on ``samples``, and the sweep.

    ``detector`` is an :class:`~rapnet.perception.onnx_detector.OnnxDetector`; use
    samples that are neither training nor test data.
    """
    from rapnet.perception.evaluate import evaluate_detector

    sweep = []
    for th in thresholds:
        e = evaluate_detector(detector.with_config(score_threshold=float(th)), samples)["boxes"]
        p, r = e["precision"], e["recall"]
        f1 = 2 * p * r / (p + r) if p + r > 0 else 0.0
        sweep.append({"threshold": float(th), "precision": p, "recall": r, "f1": f1})
    best = max(sweep, key=lambda s: s["f1"])
    return best["threshold"], sweep
