"""``rapnet render``: render a stereo dataset of the user's rig with MuJoCo."""

from __future__ import annotations

import argparse

__all__ = ["register", "run"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "render", help="render stereo pairs with exact ground truth (bin, flying, rooms)",
        description="Render stereo pairs for a rig with MuJoCo, in the dataset layout rapnet bench reads. "
                    "Resumable: finished samples in --out are skipped.",
    )
    p.add_argument("--rig", default=None, help="rig calibration (OpenCV YAML); default: the bundled AR0330 640x480 rig")
    p.add_argument("--family", choices=("bin", "flying", "rooms", "board"), default="bin",
                   help="scene family (board: a calibration checkerboard; use with --raw for calibration tests)")
    p.add_argument("--count", type=int, required=True, help="number of samples")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1, help="render processes")
    p.add_argument("--start", type=int, default=0, help="index of the first sample")
    p.add_argument("--size", default=None, help="WxH: render the rig scaled to this size (same aspect)")
    p.add_argument("--scene", default=None, help="scene config YAML (default: configs/scenes/<family>.yaml)")
    p.add_argument("--lean", action="store_true",
                   help="skip the optional gt_right.pfm and depth.pfm (about 2.5 MB less per 640x480 pair)")
    p.add_argument("--raw", action="store_true",
                   help="also write an unrectified pair (lens distortion, misaligned right camera) with its "
                        "true calibration: raw_left.png, raw_right.png, raw_calib.yaml, raw_depth.pfm")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def _size(text: str) -> tuple[int, int]:
    from rapnet.errors import ConfigError

    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--size: expected WxH such as 640x480, got {text!r}") from None
    return w, h


def run(args: argparse.Namespace) -> int:
    from rapnet.render.config import load_scene_config
    from rapnet.render.rig import default_rig_path, load_rig
    from rapnet.render.writer import render_dataset

    rig = load_rig(args.rig or default_rig_path())
    if args.size:
        rig = rig.resized(*_size(args.size))
    cfg = load_scene_config(args.family, args.scene)
    stats = render_dataset(rig, args.family, cfg, args.out, args.count, seed=args.seed, workers=args.workers,
                           start=args.start, progress=not args.no_progress, scene_config=args.scene or "default",
                           extras=(() if args.lean else ("gt_right", "depth")) + (("raw",) if args.raw else ()))
    done = stats["done"]
    print(f"{done} rendered, {stats['skipped']} already there, into {args.out}")
    if done:
        wall = stats["wall_s"]
        tot = sum(stats["times"].values())
        from rapnet.render.sample import STAGES

        t = stats["times"]
        split = ", ".join(f"{k} {t[k] / done * 1000:.0f} ms" for k in STAGES if k in t)
        print(f"{done / wall * 60:.1f} pairs/min ({wall:.1f} s wall, {args.workers} workers); "
              f"per pair and worker: {split} (sum {tot / done * 1000:.0f} ms)")
        print(f"warp check (clean, non-occluded): worst gt/zero ratio {stats['worst_ratio']}, "
              f"smallest margin to a 1-px shift {stats['worst_plus1px_margin']:.3f} grey levels; "
              f"{stats['redraws']} scene draws rejected, {stats['not_accepted']} samples kept unaccepted "
              f"(meta.json 'accepted': false)")
    return 0
