#!/usr/bin/env python
"""Train the Luo network: ``python train/train.py --config luo9n-cpu [--resume]``.

A thin program; the logic lives (tested) in :mod:`rapnet.train`. Works under
``torchrun --nproc_per_node=N`` (DDP, gloo on CPU, nccl on CUDA).
"""

from __future__ import annotations

import argparse
import sys

from rapnet.cli.train import add_arguments, run
from rapnet.errors import RapnetError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="train.py", description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except RapnetError as exc:
        print(f"train.py: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
