#!/usr/bin/env python
"""Export a trained brick detector (BrickNet) to ONNX, checked against torch.

    python export/export_detector.py --checkpoint runs/bricknet-cpu/last.pt \
        --out rapnet/weights/bricks.onnx [--val data/detector/val] [--eval data/detector/test ...] [--json report.json]

Writes one self-contained .onnx in the contract of rapnet.perception.onnx_detector
(detector name ``onnx:bricks`` when saved as rapnet/weights/bricks.onnx), verifies its
outputs against torch on random images and the bundled bin scene (exits non-zero beyond
--tol), with --val chooses the score threshold of best F1 on those renders and records it
in the model's metadata (with class-agnostic NMS: one brick per place), and with --eval measures precision/recall of the exported model through
OnnxDetector on held-out rendered bins. The logic lives in rapnet.perception.bricknet_export.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True, help="a .pt training checkpoint of train/train_detector.py")
    p.add_argument("--out", default=str(ROOT / "rapnet" / "weights" / "bricks.onnx"), help="output .onnx (default %(default)s)")
    p.add_argument("--tol", type=float, default=1e-3, help="max abs output difference allowed (default 1e-3)")
    p.add_argument("--eval", action="append", default=[], metavar="DIR", help="held-out rendered bins (repeatable)")
    p.add_argument("--val", action="append", default=[], metavar="DIR",
                   help="renders (neither training nor --eval) to choose the score threshold on (repeatable)")
    p.add_argument("--json", help="write the report as JSON here")
    args = p.parse_args(argv)

    import numpy as np
    import torch

    from rapnet.errors import RapnetError
    from rapnet.io import atomic_write_text
    from rapnet.io.images import read_image
    from rapnet.perception.bricknet_export import choose_threshold, export_bricknet, set_metadata, verify_bricknet
    from rapnet.perception.evaluate import evaluate_detector
    from rapnet.perception.onnx_detector import OnnxDetector
    from rapnet.train.detector import load_bricknet
    from rapnet.train.detector_data import find_bin_samples

    torch.set_num_threads(1)
    try:
        net, info = load_bricknet(args.checkpoint)
        path = export_bricknet(net, args.out, info)
        rng = np.random.default_rng(0)
        scene = read_image(ROOT / "rapnet" / "data" / "bin_scene" / "000000" / "left.png")[..., ::-1]
        images = [("random 96x128", rng.random((1, 3, 96, 128), dtype=np.float32)),
                  ("bundled bin scene 640x480", np.ascontiguousarray(scene.transpose(2, 0, 1)[None] / 255.0, np.float32))]
        ver = verify_bricknet(net, path, images, args.tol)
        rep = {"model": str(path), "bytes": path.stat().st_size, "info": info, "verify": ver}
        if args.val:
            th, sweep = choose_threshold(OnnxDetector(path, class_agnostic_nms=True), find_bin_samples(args.val))
            set_metadata(path, score_threshold=th, class_agnostic_nms="true")
            rep["threshold"] = {"chosen": th, "on": args.val, "sweep": sweep}
        det = OnnxDetector(path)
        rep["post_processing"] = {"score_threshold": det.config.score_threshold, "nms_iou": det.config.nms_iou,
                                  "class_agnostic_nms": det.config.class_agnostic_nms}
        if args.eval:
            rep["eval"] = {d: evaluate_detector(det, find_bin_samples([d])) for d in args.eval}
    except RapnetError as exc:
        print(f"export failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path} ({rep['bytes'] / 1e6:.2f} MB, {info.get('steps', '?')} steps)")
    for r in ver:
        print(f"  verify {r['name']:28s} peaks {r['peaks']:3d}  max|diff| {r['max_abs_diff']:.2e}")
    if "threshold" in rep:
        print("  score threshold on " + ", ".join(args.val) + ": " + ", ".join(
            f"{s['threshold']:.2f}: P {s['precision']:.3f} R {s['recall']:.3f} F1 {s['f1']:.3f}" for s in rep["threshold"]["sweep"]))
    print(f"  post-processing: {rep['post_processing']}")
    for d, e in rep.get("eval", {}).items():
        b, c = e["boxes"], e["colour"]
        print(f"  {d}: {e['images']} images, IoU>={e['iou']}, bricks >= {e['min_pixels']} px: boxes P {b['precision']:.3f} "
              f"R {b['recall']:.3f} (tp {b['tp']} fp {b['fp']} fn {b['fn']}, mean IoU {b['mean_iou']:.2f}); "
              f"with colour P {c['precision']:.3f} R {c['recall']:.3f}; {1e3 * e['seconds_per_image']:.0f} ms/image")
    if args.json:
        atomic_write_text(args.json, json.dumps(rep, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
