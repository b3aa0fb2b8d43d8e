"""The ``rapnet`` command.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a function taking
the parsed arguments and returning an exit code. A :class:`~rapnet.errors.RapnetError`
from any subcommand ends in one line ``rapnet CMD: error: ...`` on stderr and exit
status 2. Modules import heavy libraries (torch,
mujoco) inside their run functions, so ``rapnet --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from rapnet.errors import RapnetError

__all__ = ["main", "build_parser", "EXIT_BAD_INPUT"]

EXIT_BAD_INPUT = 2
"""Exit status of a subcommand stopped by a :class:`~rapnet.errors.RapnetError` (as argparse's usage errors)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rapnet",
        description="Stereo perception for a bin-picking robot: calibrate, render, train, match, bench.",
    )
    from rapnet import __version__

    parser.add_argument("--version", action="version", version=f"rapnet {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except RapnetError as exc:  # bad input: one line saying what was wrong, no traceback
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"rapnet {args.command}: error: {message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"rapnet {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
