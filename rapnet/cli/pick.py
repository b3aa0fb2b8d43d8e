"""``rapnet pick``: the main job. Sort the bricks of a tray into the bins of their class.

With no arguments: one episode in the simulated cell (``rapnet.sim``), perceived through
its rendered cameras with the shipped ONNX matcher, driven by the simulated arm; prints a
table of the picks and writes an image strip of the episode. ``--episodes N --seed S``
runs N random bins (seeds S, S+1, ...) and reports the fraction of bricks sorted into
the right bin; ``--method A,B`` runs the same bins with each matcher, side by side.
"""

from __future__ import annotations

import argparse
import json
import time

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("pick", help="sort the bricks of a tray into bins (simulated cell by default)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=1, help="random bins to sort (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first bin; episode k uses seed + k")
    p.add_argument("--method", default="luo-onnx-roi",
                   help="stereo preset(s) of the per-brick ROI matching, comma-separated (default luo-onnx-roi)")
    p.add_argument("--bricks", type=int, default=None, help="bricks per bin (default: the scene config's)")
    p.add_argument("--cell", default=None, help="cell config (default: the simulated cell, configs/arm/cell_sim.yaml)")
    p.add_argument("--perception", default=None, help="perception config (default configs/perception/bricks.yaml)")
    p.add_argument("--max-picks", type=int, default=40, help="pick attempts per episode at most")
    p.add_argument("--json", default=None, help="write the summary (and every pick) as JSON")
    p.add_argument("--strip", default="out/pick.png", help="annotated image strip of the (first) episode")
    p.add_argument("--video", default=None, help="annotated MP4 of the (first) episode")
    p.add_argument("--record", default=None, help="Rerun recording (.rrd) of the (first) episode (needs rerun-sdk)")
    p.add_argument("--handover", action="store_true",
                   help="handover mode: follow a brick moved in front of the cameras and take it with the gripper")
    p.add_argument("--quiet", action="store_true", help="no per-pick lines")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rapnet.errors import ConfigError

    if args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
    methods = [m.strip() for m in args.method.split(",") if m.strip()]
    if not methods:
        raise ConfigError("--method names no preset")
    from rapnet.stereo import preset_path

    for m in methods:
        preset_path(m)  # an unknown preset fails here, before any rendering
    if args.handover:
        return _handover(args, methods[0])
    from rapnet.bench.pick import format_summary, run_pick_bench

    t0 = time.perf_counter()
    summary = run_pick_bench(methods, episodes=args.episodes, seed=args.seed, bricks=args.bricks,
                             cell_path=args.cell, perception_path=args.perception, max_picks=args.max_picks,
                             strip=args.strip, video=args.video, record=args.record,
                             log=None if args.quiet else print)
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    print(format_summary(summary))
    if args.json:
        from rapnet.io.atomic import atomic_write_text

        atomic_write_text(args.json, json.dumps(summary, indent=1))
        print(f"wrote {args.json}")
    for k in ("strip", "video", "record"):
        if summary.get(k):
            print(f"wrote {summary[k]}")
    return 0


def _handover(args: argparse.Namespace, method: str) -> int:
    """Handover in the simulated cell: a brick held out over the tray (brought to a point
    and held there with a hand's tremor), one episode per seed."""
    import numpy as np

    from rapnet.arm.driver import make_driver
    from rapnet.io.media import write_strip
    from rapnet.pipeline import run_handover
    from rapnet.sim import HandoverPath, SimCell

    path = HandoverPath(centre_m=(0.22, 0.02, 0.13), amplitude_m=(0.003, 0.004, 0.002), period_s=2.5)
    runs = []
    for k in range(args.episodes):
        with SimCell(cell=args.cell, seed=args.seed + k, bricks=args.bricks, tool="gripper", handover=path) as sim:
            driver = make_driver("sim", sim.cell.arm, cell=sim, tool="gripper")
            driver.connect()
            hid = sim.handover_id

            def truth():
                return next(o.position for o in sim.truth() if o.id == hid)

            try:
                res = run_handover(sim, driver, sim.cell, method=method, truth=truth)
            finally:
                driver.disconnect()
        errs = np.array(res.fix_errors_m) * 1000
        runs.append({"seed": args.seed + k, "grasped": bool(res.holding), "frames": res.frames,
                     "stop_reason": res.stop_reason,
                     "median_fix_error_mm": float(np.median(errs)) if errs.size else None,
                     "ms_per_frame": {s: round(1000 * v / max(1, res.frames), 1) for s, v in res.stage_s.items()}})
        r = runs[-1]
        print(f"seed {r['seed']}: {'grasped' if r['grasped'] else 'missed'} after {r['frames']} frames; "
              f"{r['stop_reason']}; fix error median "
              f"{'-' if r['median_fix_error_mm'] is None else format(r['median_fix_error_mm'], '.1f')} mm; per frame "
              + ", ".join(f"{s} {v:.0f} ms" for s, v in r["ms_per_frame"].items()))
        if k == 0 and args.strip and res.images:
            print(f"wrote {write_strip(res.images, args.strip)}")
    summary = {"mode": "handover", "method": method, "episodes": args.episodes,
               "grasped_fraction": sum(r["grasped"] for r in runs) / len(runs), "runs": runs}
    print(f"handover ({method}): {sum(r['grasped'] for r in runs)}/{len(runs)} grasped")
    if args.json:
        import json

        from rapnet.io.atomic import atomic_write_text

        atomic_write_text(args.json, json.dumps(summary, indent=1))
        print(f"wrote {args.json}")
    return 0 if summary["grasped_fraction"] > 0 else 1
