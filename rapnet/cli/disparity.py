"""``rapnet disparity``: disparity of a rectified pair with a stereo preset."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

__all__ = ["register", "run", "BUNDLED_PAIR"]

# The rendered bin scene of the default rig (its rig.yaml lies one folder up).
BUNDLED_PAIR = Path(__file__).resolve().parents[1] / "data" / "bin_scene" / "000000"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "disparity",
        help="compute a disparity map from a rectified stereo pair",
        description=(
            "Match LEFT against RIGHT (rectified; x_right = x_left - d) with a stereo preset and "
            "write the disparity (PFM or 16-bit PNG) and a colour picture. Without images, the "
            "bundled bin scene (rendered for the course rig) is used. Prints the time and the density, "
            "bad-2 where a gt.pfm lies next to the left image, and the depth range where a rig.yaml "
            "lies beside it or one folder up."
        ),
    )
    p.add_argument("left", nargs="?", help="left image (default: the bundled bin scene)")
    p.add_argument("right", nargs="?", help="right image")
    p.add_argument("--method", default="census-sgm", metavar="PRESET",
                   help="preset name or YAML path (default census-sgm; see --list)")
    p.add_argument("--ndisp", type=int, help="disparities to search (default: the pair's meta.json or the preset)")
    p.add_argument("--dmin", type=int, default=0, help="smallest disparity (default 0)")
    p.add_argument("--out", metavar="D.pfm", help="disparity file (.pfm float, or .png 16-bit)")
    p.add_argument("--png", metavar="D.png", help="colour-mapped picture of the disparity")
    p.add_argument("--list", action="store_true", help="list the presets and exit")
    p.set_defaults(func=run)


def _ndisp_from_meta(left: Path) -> int | None:
    meta = left.parent / "meta.json"
    if meta.is_file():
        try:
            n = json.loads(meta.read_text()).get("ndisp")
        except (json.JSONDecodeError, AttributeError):
            return None
        return int(n) if isinstance(n, (int, float)) else None
    return None


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from rapnet.errors import ConfigError
    from rapnet.io import load_calibration, read_disparity, read_image, write_disparity, write_disparity_color
    from rapnet.metrics import bad_pixel_rate
    from rapnet.stereo import StereoMatcher, list_presets

    if args.list:
        for name in list_presets():
            print(f"{name:14s} {StereoMatcher.from_preset(name).config.description}")
        return 0
    if (args.left is None) != (args.right is None):
        raise ConfigError("give both LEFT and RIGHT images, or neither (the bundled pair)")
    left_path = Path(args.left) if args.left else BUNDLED_PAIR / "left.png"
    right_path = Path(args.right) if args.right else BUNDLED_PAIR / "right.png"
    matcher = StereoMatcher.from_preset(args.method)
    ndisp = args.ndisp or _ndisp_from_meta(left_path) or matcher.config.ndisp
    left, right = read_image(left_path), read_image(right_path)
    if left.shape[0] > 16 and left.shape == right.shape:  # load the compiled kernels untimed
        matcher.compute(left[:16], right[:16], args.dmin, args.dmin + ndisp)
    t0 = time.perf_counter()
    disp = matcher.compute(left, right, args.dmin, args.dmin + ndisp)
    dt = time.perf_counter() - t0
    h, w = disp.shape
    print(f"{matcher.config.name}: {w}x{h}, disparities [{args.dmin}, {args.dmin + ndisp}), "
          f"{dt:.3f} s ({dt / (w * h / 1e6):.3f} s/MPix), density {100 * disp.density:.1f} %")
    gt_path = left_path.parent / "gt.pfm"
    if gt_path.is_file():
        gt = read_disparity(gt_path)
        if gt.shape == disp.shape:
            bad2 = bad_pixel_rate(disp.data, gt, 2.0)
            print(f"ground truth {gt_path}: bad-2 {bad2:.2f} % of {int(np.isfinite(gt).sum())} pixels")
    rig_path = next((p for p in (left_path.parent / "rig.yaml", left_path.parent.parent / "rig.yaml")
                     if p.is_file()), None)
    if rig_path is not None:
        calib = load_calibration(rig_path)
        if calib.image_size == (w, h):
            z = disp.to_depth(calib.focal_px, calib.baseline_m)
            if np.isfinite(z).any():
                lo, med, hi = np.nanpercentile(z, [5, 50, 95])
                print(f"depth with {rig_path.name} (f {calib.focal_px:.1f} px, baseline "
                      f"{1000 * calib.baseline_m:.1f} mm): median {med:.3f} m, 5-95 % {lo:.3f}-{hi:.3f} m")
    if args.out:
        write_disparity(args.out, disp.data)
        print(f"wrote {args.out}")
    if args.png:
        write_disparity_color(args.png, disp.data)  # colours span the 1-99 % range of the map
        print(f"wrote {args.png}")
    return 0
