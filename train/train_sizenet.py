#!/usr/bin/env python
"""Train the size model: ``python train/train_sizenet.py [--resume]`` (defaults: the shipped recipe).

A thin program; the logic lives (tested) in :mod:`rapnet.train.sizenet`. It writes the samples of
each render seed (``--samples``/<seed>.npz: the targets that the ``--method`` pipeline locates on the
localisation bench's bin_robot renders of that seed, rendered when not cached), trains on all
seeds but the ``--val`` ones (checkpoints and metrics.jsonl in ``--out``), and exports the ONNX
file the pipeline loads (``--onnx``). Every stage resumes: seeds with a file are kept, and
``--resume`` continues training from ``--out``/last.pt.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="train_sizenet.py", description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="5611-5660", help="render seeds of the samples (A-B,C)")
    p.add_argument("--val", default="5611-5613", help="seeds held out for validation")
    p.add_argument("--method", default="luo-onnx-roi", help="the pipeline's ROI preset that locates the targets")
    p.add_argument("--samples", default="data/sizenet", help="folder of the per-seed samples")
    p.add_argument("--out", default="runs/sizenet", help="checkpoints and metrics")
    p.add_argument("--onnx", default="runs/sizenet/sizes.onnx", help="the exported model")
    p.add_argument("--epochs", type=int, default=15)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--resume", action="store_true", help="continue from --out/last.pt")
    args = p.parse_args(argv)

    import os
    os.environ.setdefault("MUJOCO_GL", "egl")
    from tqdm import tqdm

    from rapnet.errors import RapnetError
    from rapnet.train.sizenet import export_sizenet, load_samples, train_sizenet, write_seed_samples

    try:
        seeds, val = _seeds(args.seeds), set(_seeds(args.val))
        files = {s: write_seed_samples(args.samples, s, args.method) for s in tqdm(seeds, desc="samples")}
        train = load_samples([f for s, f in files.items() if s not in val])
        held = load_samples([f for s, f in files.items() if s in val]) if val & set(seeds) else None
        print(f"{len(train['label'])} training samples, {0 if held is None else len(held['label'])} validation", flush=True)
        net = train_sizenet(train, held, args.out, epochs=args.epochs, threads=args.threads, resume=args.resume)
        print(f"wrote {export_sizenet(net, args.onnx)}")
    except RapnetError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
