"""``rapnet train``: train the Luo network from a YAML config (also ``train/train.py``)."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register", "run", "config_path", "TRAIN_CONFIG_DIR"]

TRAIN_CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs" / "train"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "train",
        help="train the siamese matching network on rendered pairs",
        description=(
            "Train a Luo network as a YAML config says (rapnet/configs/train/*.yaml, or a path). "
            "Checkpoints go to out_dir; --resume continues from out_dir/last.pt to the same "
            "weights as an uninterrupted run. Several processes: torchrun --nproc_per_node=N "
            "train/train.py --config C."
        ),
    )
    add_arguments(p)
    p.set_defaults(func=run)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", required=True, metavar="NAME|FILE.yaml",
                   help="a config name in rapnet/configs/train/ or a YAML file")
    p.add_argument("--resume", action="store_true", help="continue from <out_dir>/last.pt")
    p.add_argument("--out-dir", metavar="DIR", help="override out_dir")
    p.add_argument("--steps", type=int, help="override steps")
    p.add_argument("--device", help="override device (auto, cpu, cuda, cuda:N)")
    p.add_argument("--threads", type=int, help="override torch CPU threads")
    p.add_argument("--max-minutes", type=float, help="stop with a checkpoint after this wall time")
    p.add_argument("--data", action="append", metavar="DIR", help="override data.train (repeatable)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def config_path(name: str) -> Path:
    """A config file path from a name in rapnet/configs/train/ or a path."""
    from rapnet.errors import ConfigError

    p = Path(name)
    if p.is_file():
        return p
    q = TRAIN_CONFIG_DIR / f"{name}.yaml"
    if q.is_file():
        return q
    known = sorted(f.stem for f in TRAIN_CONFIG_DIR.glob("*.yaml"))
    raise ConfigError(f"training config {name!r} not found (a file, or one of {known})")


def run(args: argparse.Namespace) -> int:
    from rapnet.train.config import load_config
    from rapnet.train.loop import Trainer

    over: dict = {}
    for key, attr in (("out_dir", "out_dir"), ("steps", "steps"), ("device", "device"),
                      ("threads", "threads"), ("max_minutes", "max_minutes")):
        if getattr(args, attr) is not None:
            over[key] = getattr(args, attr)
    if args.no_progress:
        over["progress"] = False
    if args.data:
        over["data"] = {"train": args.data}
    cfg = load_config(config_path(args.config), over)
    trainer = Trainer(cfg, resume=args.resume)
    try:
        res = trainer.run()
    finally:
        trainer.close()
    if trainer.dist.is_main:
        print(f"trained {res['step']} steps; weights in {Path(cfg.out_dir) / 'final.safetensors'}")
    return 0
