"""``rapnet roi``: disparity of one bounding box over the disparities of a depth range."""

from __future__ import annotations

import argparse

__all__ = ["register", "run"]


def _ints(text: str, n: int, what: str) -> tuple[int, ...]:
    from rapnet.errors import ConfigError

    try:
        vals = tuple(int(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != n:
        raise ConfigError(f"{what}: expected {n} comma-separated integers, got {text!r}")
    return vals


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "roi",
        help="match only a bounding box, over the disparities of a depth range",
        description=(
            "Crop the box (plus the context the method reads) on the left, the columns its "
            "pixels can match on the right, search only d in [floor(T*f/z_max), ceil(T*f/z_min)] "
            "(with --calib and --depth) or [--dmin, --dmin + --ndisp), and write the disparity in "
            "full-image coordinates (NaN outside the box). Inside the box the result equals the "
            "full-frame result of local chains (WTA and its refinements); see rapnet.roi."
        ),
    )
    p.add_argument("left", help="left rectified image")
    p.add_argument("right", help="right rectified image")
    p.add_argument("--box", required=True, metavar="X,Y,W,H", help="box in the left image, pixels")
    p.add_argument("--method", default="luo-onnx-sgm", metavar="PRESET", help="stereo preset (default luo-onnx-sgm)")
    p.add_argument("--calib", metavar="RIG.yaml", help="rectified calibration (OpenCV YAML) for --depth")
    p.add_argument("--depth", metavar="ZMIN,ZMAX", help="depth range in metres (needs --calib)")
    p.add_argument("--dmin", type=int, default=0, help="smallest disparity, without --depth (default 0)")
    p.add_argument("--ndisp", type=int, default=64, help="disparities, without --depth (default 64)")
    p.add_argument("--extra-margin", type=int, default=0, help="context pixels added on every side (SGM)")
    p.add_argument("--out", metavar="D.pfm", help="disparity file (.pfm or 16-bit .png)")
    p.add_argument("--png", metavar="D.png", help="colour-mapped picture of the disparity")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from rapnet.errors import ConfigError
    from rapnet.io import load_calibration, read_image, write_disparity, write_disparity_color
    from rapnet.roi import disparity_search_range, match_roi
    from rapnet.stereo import StereoMatcher

    box = _ints(args.box, 4, "--box")
    left, right = read_image(args.left), read_image(args.right)
    if args.depth:
        if not args.calib:
            raise ConfigError("--depth needs --calib (the rig's focal length and baseline)")
        try:
            z_min, z_max = (float(v) for v in args.depth.split(","))
        except ValueError:
            raise ConfigError(f"--depth: expected ZMIN,ZMAX in metres, got {args.depth!r}") from None
        d_min, d_max = disparity_search_range(load_calibration(args.calib), z_min, z_max, left.shape[1])
    else:
        d_min, d_max = args.dmin, args.dmin + args.ndisp
    matcher = StereoMatcher.from_preset(args.method)
    r = match_roi(matcher, left, right, box, d_min, d_max, args.extra_margin)
    d = r.disparity
    inside = d.data[box[1]:box[1] + box[3], box[0]:box[0] + box[2]]
    print(f"{matcher.config.name}: box {box[2]}x{box[3]} at ({box[0]}, {box[1]}), disparities "
          f"[{d_min}, {d_max}), {1000 * r.timings['total']:.0f} ms, density in box "
          f"{100 * float(np.isfinite(inside).mean()):.1f} %")
    if args.out:
        write_disparity(args.out, d.data)
        print(f"wrote {args.out}")
    if args.png:
        write_disparity_color(args.png, d.data, vmin=float(d_min), vmax=float(d_max - 1))
        print(f"wrote {args.png}")
    return 0
