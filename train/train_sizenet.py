#!/usr/bin/env python
"""Train the size model: ``python train/train_sizenet.py [--resume]`` (defaults: the shipped recipe).

A thin program; the logic lives (tested) in :mod:`rapnet.train.sizenet`. For each ``--data
PRESET:SEEDS`` it writes the samples of each render seed (``--samples``/PRESET/<seed>.npz: the
targets that the pipeline with that ROI preset locates on the localisation bench's bin_robot
renders of that seed, rendered when not cached), trains on all seeds but the ``--val`` ones
(checkpoints and metrics.jsonl in ``--out``), and exports the ONNX file the pipeline loads
(``--onnx``). Every stage resumes: seeds with a file are kept, and ``--resume`` continues
training from ``--out``/last.pt.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
#: The shipped model's samples: the learned ROI preset on 50 seeds, the classical ones on 20.
DEFAULT_DATA = ("luo-onnx-roi:5611-5660", "census-sgm:5611-5630", "sad:5611-5630")


def _seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="train_sizenet.py", description=__doc__.splitlines()[0])
    p.add_argument("--data", action="append", metavar="PRESET:SEEDS",
                   help="the ROI preset that locates the targets and the render seeds (A-B,C); repeatable "
                        f"(default: {' '.join(DEFAULT_DATA)})")
    p.add_argument("--val", default="5611-5613", help="seeds held out for validation (of every preset)")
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
        val = set(_seeds(args.val))
        jobs = []
        for spec in args.data or DEFAULT_DATA:
            preset, sep, seeds = spec.partition(":")
            if not sep or not preset:
                raise RapnetError(f"--data {spec!r}: expected PRESET:SEEDS, e.g. luo-onnx-roi:5611-5660")
            jobs += [(preset, s) for s in _seeds(seeds)]
        files = [(s, write_seed_samples(Path(args.samples) / preset, s, preset))
                 for preset, s in tqdm(jobs, desc="samples")]
        train = load_samples([f for s, f in files if s not in val])
        held = load_samples([f for s, f in files if s in val]) if any(s in val for s, _ in files) else None
        print(f"{len(train['label'])} training samples, {0 if held is None else len(held['label'])} validation", flush=True)
        net = train_sizenet(train, held, args.out, epochs=args.epochs, threads=args.threads, resume=args.resume)
        print(f"wrote {export_sizenet(net, args.onnx)}")
    except RapnetError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
