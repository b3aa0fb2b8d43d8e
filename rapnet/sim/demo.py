"""``python -m rapnet.sim``: render the simulated
cell with the arm at its view pose, an overview of the whole cell, and list the truth."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Optional

import numpy as np

__all__ = ["main"]


def main(argv: Optional[list[str]] = None) -> int:
    """``python -m rapnet.sim``: render the cell with the arm at its view pose."""
    ap = argparse.ArgumentParser(prog="python -m rapnet.sim", description=main.__doc__)
    ap.add_argument("--png", type=Path, help="left camera image (BGR PNG) at the view pose")
    ap.add_argument("--overview", type=Path, help="overview image of the whole cell")
    ap.add_argument("--pose-deg", type=float, nargs=4, metavar=("BASE", "REAR", "FORE", "WRIST"),
                    help="arm joints for the images (default: the cell's view pose)")
    ap.add_argument("--size", default="640x480", help="image size WxH (the bundled rig, rescaled)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--bricks", type=int, default=None)
    ap.add_argument("--handover", action="store_true", help="add the scripted handover brick")
    ap.add_argument("--write-calibration", type=Path, metavar="DIR",
                    help="write rig.yaml and T_base_cam.yaml of the simulated mount into DIR")
    args = ap.parse_args(argv)
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        ap.error(f"--size must be WxH, e.g. 640x480, got {args.size!r}")
    from rapnet.errors import RapnetError
    from rapnet.io import write_image
    from rapnet.render.rig import default_rig_path, load_rig
    from rapnet.sim.cell import SimCell
    from rapnet.sim.world import HandoverPath

    try:
        rig = load_rig(default_rig_path()).resized(w, h)
        handover = HandoverPath() if args.handover else None
        with SimCell(rig=rig, seed=args.seed, bricks=args.bricks, handover=handover) as sc:
            if args.pose_deg is not None:
                sc.set_arm(np.radians(args.pose_deg))
            if args.png:
                write_image(args.png, sc.capture().left)
                print(f"wrote {args.png}")
            if args.overview:
                write_image(args.overview, sc.render_overview())
                print(f"wrote {args.overview}")
            if args.write_calibration:
                for k, v in sc.write_calibration(args.write_calibration).items():
                    print(f"wrote {k}: {v}")
            for o in sc.truth():
                print(f"  #{o.id:<3d} {o.label or o.cls:26s} {o.region:9s} at "
                      f"({o.position[0] * 1000:6.1f}, {o.position[1] * 1000:6.1f}, {o.position[2] * 1000:5.1f}) mm")
    except RapnetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
