"""``rapnet rig plan``: choose a baseline from the working depth range.

Example::

    rapnet rig plan --hfov 70 --width 640 --z 0.25:0.6 --baseline 0.04:0.12 --subpixel 0.25 --plot plan.png
"""

from __future__ import annotations

import argparse

__all__ = ["register", "run_plan"]


def register(subparsers) -> None:
    p = subparsers.add_parser("rig", help="plan a stereo rig (baseline vs depth resolution)")
    sub = p.add_subparsers(dest="rig_command", metavar="ACTION")
    plan = sub.add_parser("plan", help="disparity range and depth step per baseline",
                          formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    plan.add_argument("--hfov", type=float, required=True, help="horizontal field of view, degrees")
    plan.add_argument("--width", type=int, required=True, help="image width, pixels")
    plan.add_argument("--z", required=True, help="working depth range z_min:z_max, metres")
    plan.add_argument("--baseline", required=True,
                      help="baselines in metres: a value, a:b (with --steps values) or a:b:step")
    plan.add_argument("--steps", type=int, default=5, help="number of baselines for a:b")
    plan.add_argument("--subpixel", type=float, default=0.25, help="matcher's disparity accuracy, pixels")
    plan.add_argument("--plot", help="write a plot of depth step vs depth (PNG/PDF/SVG)")
    plan.set_defaults(func=run_plan)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run_plan(args) -> int:
    from rapnet.calib.planner import format_plan, parse_range, plan_rig, plot_plan
    from rapnet.errors import ValueRangeError

    z = parse_range(args.z, 2)
    if len(z) != 2:
        raise ValueRangeError(f"--z needs z_min:z_max, got {args.z!r}")
    baselines = parse_range(args.baseline, args.steps)
    f, rows = plan_rig(args.hfov, args.width, (z[0], z[1]), baselines, args.subpixel)
    print(format_plan(f, rows, (z[0], z[1]), args.subpixel, args.width))
    if args.plot:
        plot_plan(args.plot, f, rows, (z[0], z[1]), args.subpixel)
        print(f"plot written to {args.plot}")
    return 0
