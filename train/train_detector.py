#!/usr/bin/env python
"""Train the brick detector: ``python train/train_detector.py --config bricknet-cpu [--resume]``.

A thin program; the logic lives (tested) in :mod:`rapnet.train.detector`. Checkpoints go
to the config's out_dir (``last.pt``, ``ckpt_<step>.pt``, atomic), with metrics.csv and
curves.png; export with ``python export/export_detector.py --checkpoint OUT/last.pt``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
CONFIG_DIR = ROOT / "rapnet" / "configs" / "detector"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="train_detector.py", description=__doc__.splitlines()[0])
    p.add_argument("--config", required=True, metavar="NAME|FILE.yaml",
                   help="a config name in rapnet/configs/detector/ or a YAML file")
    p.add_argument("--resume", action="store_true", help="continue from <out_dir>/last.pt")
    p.add_argument("--out-dir", help="override out_dir")
    p.add_argument("--steps", type=int, help="override steps")
    p.add_argument("--threads", type=int, help="override torch CPU threads")
    p.add_argument("--max-minutes", type=float, help="stop with a checkpoint after this wall time")
    p.add_argument("--data", action="append", metavar="DIR", help="override data (repeatable)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)

    from rapnet.errors import RapnetError
    from rapnet.train.detector import DetectorTrainer, load_detector_config

    path = Path(args.config)
    if not path.suffix:
        path = CONFIG_DIR / f"{args.config}.yaml"
    try:
        if not path.is_file():
            known = ", ".join(sorted(q.stem for q in CONFIG_DIR.glob("bricknet*.yaml")))
            raise RapnetError(f"config {args.config!r} not found (known detector configs: {known})")
        cfg = load_detector_config(path, out_dir=args.out_dir, steps=args.steps, threads=args.threads,
                                   max_minutes=args.max_minutes, data=args.data,
                                   progress=False if args.no_progress else None)
        trainer = DetectorTrainer(cfg, resume=args.resume)
        last = trainer.run()
    except RapnetError as exc:
        print(f"train_detector.py: error: {exc}", file=sys.stderr)
        return 1
    print(f"step {last['step']}: loss {last.get('loss', float('nan')):.4f}; checkpoints in {cfg.out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
