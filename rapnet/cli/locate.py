"""``rapnet locate``: bricks in a rectified stereo pair -> JSON targets and an annotated picture."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register", "run", "bundled_scene"]


def bundled_scene() -> Path:
    return Path(__file__).resolve().parent.parent / "data" / "bin_scene"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "locate", help="detect and locate bricks in a rectified stereo pair",
        description=("Full-frame disparity for detection (the config's detection_method), colour-and-shape "
                     "detection inside the tray, ROI stereo per brick with --method over the config's depth "
                     "range, and each brick's top face in 3D. With no images: the bundled bin scene."))
    p.add_argument("left", nargs="?", help="left rectified image (default: the bundled bin scene)")
    p.add_argument("right", nargs="?", help="right rectified image")
    p.add_argument("--rig", metavar="RIG.yaml", help="rectified calibration (default: the bundled scene's rig.yaml)")
    p.add_argument("--method", default="luo-onnx-roi", metavar="PRESET",
                   help="stereo preset of the per-brick ROI matching (default luo-onnx-roi: ONNX, no torch)")
    p.add_argument("--config", metavar="bricks.yaml", help="perception config (default: the shipped bricks.yaml)")
    p.add_argument("--T-base-cam", dest="t_base_cam", metavar="FILE",
                   help="4x4 camera -> robot base transform (YAML/JSON) for base-frame positions")
    p.add_argument("--json", metavar="OUT.json", help="targets as a JSON list (written atomically)")
    p.add_argument("--png", metavar="OUT.png", help="annotated left image")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    from rapnet.errors import ConfigError
    from rapnet.io import atomic_write_text, load_calibration, read_image, write_image
    from rapnet.perception.config import load_perception_config
    from rapnet.perception.pipeline import BrickLocator, load_transform
    from rapnet.perception.report import draw_targets, target_record

    if (args.left is None) != (args.right is None):
        raise ConfigError("give both LEFT and RIGHT images, or neither (the bundled bin scene)")
    if args.left is None:
        scene = bundled_scene()
        left_p, right_p = scene / "000000" / "left.png", scene / "000000" / "right.png"
        rig_p = args.rig or scene / "rig.yaml"
    else:
        left_p, right_p, rig_p = Path(args.left), Path(args.right), args.rig
        if rig_p is None:
            raise ConfigError("--rig RIG.yaml is required with your own images (focal length and baseline)")
    left, right = read_image(left_p), read_image(right_p)
    if left.ndim != 3:
        raise ConfigError(f"{left_p}: colour detection needs a colour image, got a grey one")
    locator = BrickLocator(load_perception_config(args.config), load_calibration(rig_p), args.method,
                           load_transform(args.t_base_cam) if args.t_base_cam else None)
    res = locator.locate(left, right)
    records = [target_record(t) for t in res.targets]
    ok = sum(r["status"] == "ok" for r in records)
    print(f"{len(records)} targets ({ok} located) in {res.timings.get('total', 0):.2f} s with {args.method}")
    for r in records:
        pos = "" if r["centre_cam_m"] is None else \
            " at ({:.1f}, {:.1f}, {:.1f}) mm, yaw {:.0f} deg".format(*(1000 * v for v in r["centre_cam_m"]), r["yaw_deg"])
        print(f"  {r['id']:3d} {r['class']:24s} {r['status']:14s}{pos} {r['reason']}")
    if args.json:
        atomic_write_text(args.json, json.dumps(records, indent=1))
        print(f"wrote {args.json}")
    if args.png:
        write_image(args.png, draw_targets(left, res.targets, res.floor))
        print(f"wrote {args.png}")
    return 0
