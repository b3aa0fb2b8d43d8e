#!/usr/bin/env python
"""Export a trained Luo network to ONNX, checked against torch.

    python export/export_onnx.py --checkpoint rapnet/weights/luo9n.safetensors \
        --out rapnet/weights/luo9n.onnx [--fp16] [--int8] [--data ../shared/data/stereo]

Writes one self-contained .onnx file (dynamic height and width, metadata: preset,
receptive field, channels, training summary), verifies its features against torch on
random and real images and exits non-zero (ModelError) beyond --tol. The logic lives in
rapnet.nets.onnx_export.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DEFAULT_DATA = ROOT.parent / "shared" / "data" / "stereo"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True, help=".safetensors weights or .pt training checkpoint")
    p.add_argument("--out", required=True, help="output .onnx file (variants go beside it)")
    p.add_argument("--fp16", action="store_true", help="also write <stem>.fp16.onnx")
    p.add_argument("--int8", action="store_true", help="also write <stem>.int8.onnx (static QDQ quantisation)")
    p.add_argument("--data", default=str(DEFAULT_DATA), help="real scenes to verify on (default %(default)s)")
    p.add_argument("--tol", type=float, default=1e-4, help="max abs feature difference allowed (default 1e-4)")
    p.add_argument("--json", help="write the report as JSON here")
    args = p.parse_args(argv)

    from rapnet.errors import RapnetError
    from rapnet.io import atomic_write_text
    from rapnet.nets.onnx_export import export_checkpoint

    try:
        rep = export_checkpoint(args.checkpoint, args.out, args.data, args.tol, args.fp16, args.int8)
    except RapnetError as exc:
        print(f"export failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {rep['model']} ({rep['preset']})")
    for r in rep["verify"]:
        print(f"  verify {r['name']:36s} {r['shape'][1]:4d}x{r['shape'][0]:<4d} max|diff| {r['max_abs_diff']:.2e}")
    if "table" in rep:
        print("\n| variant | s / 640x480 features, best / median | max abs diff | rel diff | WTA agreement |")
        print("|---|---|---|---|---|")
        for r in rep["table"]:
            print(f"| {r['variant']} | {r['seconds']:.3f} / {r['median_s']:.3f} | {r['max_abs_diff']:.2e} | "
                  f"{r['rel_diff']:.2e} | {100 * r['wta_agree']:.2f} % |")
    if args.json:
        atomic_write_text(args.json, json.dumps(rep, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
