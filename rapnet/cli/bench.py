"""``rapnet bench``: stereo methods x datasets -> JSON, Markdown table and plot."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register", "run"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "bench",
        help="benchmark stereo methods on datasets with ground truth",
        description=(
            "Run each method on every scene (methods interleaved per scene, only the matching "
            "timed) and write the per-scene results, per-dataset summaries and the machine to "
            "JSON, a Markdown table beside it (.md) and optionally a bad-2 vs s/MPix plot."
        ),
    )
    p.add_argument("--data", action="append", default=[], metavar="DIR",
                   help="dataset folder of scenes, or one scene folder (repeatable)")
    p.add_argument("--suite", action="append", default=[], choices=["robustness", "speed", "localisation"],
                   help="generated suite with exact ground truth (repeatable; combines with --data), or "
                        "'speed': the timing suite of the learned matcher (rapnet.bench.speed; runs alone, "
                        "--method then names network presets, default luo9s,luo9c,luo9n)")
    p.add_argument("--count", type=int, default=12,
                   help="scenes of --suite localisation (rendered once into a cache; default 12)")
    p.add_argument("--scenes", choices=["render", "cell"], default="render",
                   help="scenes of --suite localisation: rendered bin_robot samples (default) or captures "
                        "of the simulated work cell (rapnet.sim.SimCell, seeds --seed .. --seed+count-1)")
    p.add_argument("--speed-size", default="640x480", metavar="WxH",
                   help="frame size of --suite speed (default 640x480; its box and ranges scale with it)")
    from rapnet.bench.peers import preset_names

    p.add_argument("--method", metavar="A,B,...",
                   help="comma-separated methods: peers opencv-bm, opencv-sgbm, elas (needs "
                        "pyelas), or rapnet presets (" + ", ".join(preset_names()) + "); required "
                        "except for --suite speed")
    p.add_argument("--json", required=True, metavar="OUT.json", help="results file (written atomically)")
    p.add_argument("--plot", metavar="OUT.png", help="bad-2 against s/MPix per method")
    p.add_argument("--seed", type=int, default=0, help="seed of the generated suites (default 0)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table on stdout")
    p.set_defaults(func=run)


def _samples(args: argparse.Namespace):
    """(lazy iterable of samples, count) over every --data folder and --suite."""
    from rapnet.bench.suites import make_suite
    from rapnet.io import iter_scenes

    suites = [make_suite(name, seed=args.seed) for name in args.suite]
    # count scenes up front (one folder listing each, raising early on a missing folder)
    # so the bar has a length; KITTI folders count 0 and leave the bar open-ended
    counts = [sum(1 for _ in _scene_dirs(Path(d))) for d in args.data]

    def gen():
        for d in args.data:
            yield from iter_scenes(d)
        for s in suites:
            yield from s

    total = sum(counts) + sum(len(s) for s in suites) if all(counts) else None
    return gen(), total


def _scene_dirs(p: Path):
    from rapnet.errors import DatasetError

    if not p.is_dir():
        raise DatasetError(f"dataset folder not found: {p}")
    marks = (("left.png", "right.png"), ("im0.png", "im1.png"))
    if any(all((p / f).is_file() for f in m) for m in marks):
        yield p
        return
    for c in sorted(p.iterdir()):
        if c.is_dir() and any(all((c / f).is_file() for f in m) for m in marks):
            yield c


def run(args: argparse.Namespace) -> int:
    import os

    from rapnet.bench import core, peers, report
    from rapnet.errors import ConfigError

    if "speed" in args.suite:
        return _run_speed(args)
    if "localisation" in args.suite:
        return _run_localisation(args)
    if not args.data and not args.suite:
        raise ConfigError("nothing to benchmark: give --data DIR and/or --suite robustness")
    if not args.method:
        raise ConfigError("--method is required: comma-separated methods to benchmark")
    names = [m.strip() for m in args.method.split(",") if m.strip()]
    if not names or len(set(names)) != len(names):
        raise ConfigError(f"--method needs distinct comma-separated names, got {args.method!r}")
    methods = {n: peers.get_method(n) for n in names}  # every method checked before any work
    samples, total = _samples(args)
    load_start = os.getloadavg()
    rows = core.run_bench(samples, methods, total=total, progress=not args.quiet)
    summary = core.summarize(rows)
    machine = core.machine_info(load_start)
    core.write_json(args.json, rows, summary, machine)
    text = report.markdown_report(rows, summary, machine)
    report.write_markdown(Path(args.json).with_suffix(".md"), text)
    if args.plot:
        report.write_plot(args.plot, summary)
    if not args.quiet:
        print(text)
    return 0


def _run_speed(args: argparse.Namespace) -> int:
    """``--suite speed``: :func:`rapnet.bench.speed.main` with this command's options."""
    from rapnet.bench import speed
    from rapnet.errors import ConfigError

    if args.data or len(args.suite) > 1:
        raise ConfigError("--suite speed runs alone (it times its own frame pair): drop --data and other suites")
    argv = ["--out", args.json, "--size", args.speed_size] + (["--quiet"] if args.quiet else [])
    if args.method:
        argv += ["--preset", args.method]
    return speed.main(argv)


def _run_localisation(args: argparse.Namespace) -> int:
    """``--suite localisation``: :func:`rapnet.bench.localisation.main` (runs alone; seed default 2611)."""
    from rapnet.bench import localisation
    from rapnet.errors import ConfigError

    if args.data or len(args.suite) > 1:
        raise ConfigError("--suite localisation runs alone (it renders its own bin scenes): drop --data and other suites")
    if args.count < 1:
        raise ConfigError(f"--count must be at least 1, got {args.count}")
    methods = [m.strip() for m in (args.method or ",".join(localisation.DEFAULT_METHODS)).split(",") if m.strip()]
    return localisation.main(methods, args.count, args.seed if args.seed else 2611, args.json, args.quiet,
                             args.scenes)
