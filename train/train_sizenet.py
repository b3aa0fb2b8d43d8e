#!/usr/bin/env python
"""Train the size or colour model: ``python train/train_sizenet.py [--head colour] [--resume]`` (defaults: the shipped recipe).

A thin program; the logic lives (tested) in :mod:`rapnet.train.sizenet` and
:mod:`rapnet.train.colournet`. ``--head`` picks the model: ``size`` (the size model,
``sizes.onnx``) or ``colour`` (the colour model, ``colours.onnx``). For each ``--data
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
#: The shipped models' samples. Size: the learned ROI preset on 100 seeds, the classical ones on 20.
#: Colour: the learned ROI preset on 50 seeds.
DEFAULT_DATA = {"size": ("luo-onnx-roi:5611-5710", "census-sgm:5611-5630", "sad:5611-5630"),
                "colour": ("luo-onnx-roi:5611-5660",)}
#: Per head: the samples' folder, the run's folder and the exported file.
DEFAULT_PATHS = {"size": ("data/sizenet", "runs/sizenet", "runs/sizenet/sizes.onnx"),
                 "colour": ("data/colournet", "runs/colournet", "runs/colournet/colours.onnx")}


def _seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="train_sizenet.py", description=__doc__.splitlines()[0])
    p.add_argument("--head", choices=sorted(DEFAULT_DATA), default="size", help="which model (default: size)")
    p.add_argument("--data", action="append", metavar="PRESET:SEEDS",
                   help="the ROI preset that locates the targets and the render seeds (A-B,C); repeatable "
                        f"(default: size {' '.join(DEFAULT_DATA['size'])}; colour {' '.join(DEFAULT_DATA['colour'])})")
    p.add_argument("--val", default="5611-5613", help="seeds held out for validation (of every preset)")
    p.add_argument("--samples", help="folder of the per-seed samples (default: data/sizenet, data/colournet)")
    p.add_argument("--out", help="checkpoints and metrics (default: runs/sizenet, runs/colournet)")
    p.add_argument("--onnx", help="the exported model (default: runs/sizenet/sizes.onnx, runs/colournet/colours.onnx)")
    p.add_argument("--epochs", type=int, default=15)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--resume", action="store_true", help="continue from --out/last.pt")
    args = p.parse_args(argv)

    import os
    os.environ.setdefault("MUJOCO_GL", "egl")
    from tqdm import tqdm

    from rapnet.errors import RapnetError
    from rapnet.train.sizenet import SIZE_HEAD, export_sizenet, load_samples, train_sizenet, write_seed_samples

    samples_dir, out_dir, onnx_path = (getattr(args, k) or d for k, d in zip(("samples", "out", "onnx"),
                                                                            DEFAULT_PATHS[args.head]))
    try:
        if args.head == "colour":
            from rapnet.perception.config import load_perception_config
            from rapnet.train import colournet
            head = colournet.colour_head(load_perception_config().colour_names)
        else:
            head = SIZE_HEAD
        val = set(_seeds(args.val))
        jobs = []
        for spec in args.data or DEFAULT_DATA[args.head]:
            preset, sep, seeds = spec.partition(":")
            if not sep or not preset:
                raise RapnetError(f"--data {spec!r}: expected PRESET:SEEDS, e.g. luo-onnx-roi:5611-5660")
            jobs += [(preset, s) for s in _seeds(seeds)]
        files = [(s, write_seed_samples(Path(samples_dir) / preset, s, preset, head=head))
                 for preset, s in tqdm(jobs, desc="samples")]
        train = load_samples([f for s, f in files if s not in val])
        held = load_samples([f for s, f in files if s in val]) if any(s in val for s, _ in files) else None
        print(f"{len(train['label'])} training samples, {0 if held is None else len(held['label'])} validation", flush=True)
        net = train_sizenet(train, held, out_dir, epochs=args.epochs, threads=args.threads, resume=args.resume, head=head)
        print(f"wrote {export_sizenet(net, onnx_path, head)}")
    except RapnetError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
