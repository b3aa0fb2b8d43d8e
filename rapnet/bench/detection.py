"""Detectors side by side: precision/recall against the ground truth of rendered bins.

    python -m rapnet.bench.detection --detector onnx:bricks [--detector onnx:OTHER.onnx ...] \
        --data data/detector/test [--data DIR ...] [--iou 0.5] [--min-pixels 60] [--json OUT]

Each detector (a name of :func:`rapnet.perception.registry.build_detector`) runs on the left
view of every sample under each ``--data`` folder; matching as in
:mod:`rapnet.perception.evaluate` (IoU with the box of a brick's visible pixels; bricks
with fewer than ``--min-pixels`` visible pixels need not be found). Printed as a Markdown
table, with the load average (the machine is shared: compare rows of one run only).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

__all__ = ["run", "main"]


def run(detectors: list[str], data: list[str], iou: float = 0.5, min_pixels: int = 60, threads: int = 1) -> list[dict]:
    """One row per (detector, data folder): the dict of :func:`evaluate_detector` plus names."""
    from rapnet.perception.evaluate import evaluate_detector
    from rapnet.perception.registry import build_detector
    from rapnet.train.detector_data import find_bin_samples

    rows = []
    for name in detectors:
        params = {"threads": threads} if name.startswith("onnx:") else {}
        det = build_detector(name, **params)
        for d in data:
            rows.append({"detector": name, "data": d,
                         **evaluate_detector(det, find_bin_samples([d]), iou=iou, min_pixels=min_pixels)})
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--detector", action="append", required=True, help="detector name (repeatable), e.g. onnx:bricks")
    p.add_argument("--data", action="append", required=True, help="folder of rendered bins (repeatable)")
    p.add_argument("--iou", type=float, default=0.5)
    p.add_argument("--min-pixels", type=int, default=60)
    p.add_argument("--threads", type=int, default=1, help="onnxruntime threads of onnx: detectors (default 1)")
    p.add_argument("--json", help="write the rows here")
    args = p.parse_args(argv)

    from rapnet.errors import RapnetError

    try:
        rows = run(args.detector, args.data, args.iou, args.min_pixels, args.threads)
    except RapnetError as exc:
        print(f"bench detection: error: {exc}", file=sys.stderr)
        return 1
    print(f"IoU >= {args.iou}, bricks >= {args.min_pixels} visible px; load {os.getloadavg()[0]:.2f}")
    print("| detector | data | images | P | R | TP/FP/FN | mean IoU | P with colour | R with colour | ms/image |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        b, c = r["boxes"], r["colour"]
        print(f"| {r['detector']} | {Path(r['data']).name} | {r['images']} | {b['precision']:.3f} | {b['recall']:.3f} | "
              f"{b['tp']}/{b['fp']}/{b['fn']} | {b['mean_iou']:.2f} | {c['precision']:.3f} | {c['recall']:.3f} | "
              f"{1e3 * r['seconds_per_image']:.0f} |")
    if args.json:
        from rapnet.io.atomic import atomic_write_text

        atomic_write_text(args.json, json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
