"""``rapnet calibrate``: stereo calibration from checkerboard views.

Example::

    rapnet calibrate --left 'L/*.png' --right 'R/*.png' --board 9x6 --square 0.025 \\
        --out rig.yaml --drop-outliers --report report.json --plot report.png --ros-dir ros/

Writes the rig as OpenCV YAML (``--out``), optionally ROS camera_info files
(``--ros-dir``: ``left.yaml``, ``right.yaml``), the report as JSON and a picture, and a
photometric (gain/offset) correction of the right camera (``--photometric``).
"""

from __future__ import annotations

import argparse

__all__ = ["register", "run"]


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="calibrate a stereo rig from checkerboard views",
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--left", required=True, help="glob of left views (quote it), e.g. 'L/*.png'")
    p.add_argument("--right", required=True, help="glob of right views, same sorted order as --left")
    p.add_argument("--board", required=True, help="inner corners COLSxROWS, e.g. 9x6 for 10x7 squares")
    p.add_argument("--square", type=float, required=True, help="square size in metres, e.g. 0.025")
    p.add_argument("--out", required=True, help="rig file to write (OpenCV YAML)")
    p.add_argument("--drop-outliers", action="store_true", help="recalibrate without outlier views")
    p.add_argument("--report", help="write the report as JSON")
    p.add_argument("--plot", help="write a picture of coverage and a rectified pair (PNG)")
    p.add_argument("--ros-dir", help="also write ROS camera_info left.yaml / right.yaml here")
    p.add_argument("--photometric", help="fit the right camera's gain/offset to the left; write JSON")
    p.add_argument("--method", default="auto", choices=["auto", "classic", "sb"], help="corner detector")
    p.add_argument("--alpha", type=float, default=0.0, help="rectification scaling: 0 valid pixels only, 1 all")
    p.add_argument("--rational", action="store_true", help="8-coefficient distortion (wide-angle lenses)")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from rapnet.calib.calibrate import CalibrationOptions, calibrate_stereo, detect_views, read_views, view_names
    from rapnet.calib.corners import Board
    from rapnet.calib.photometric import fit_from_board_views, save_photometric
    from rapnet.calib.rectify import CvRectifier, RectificationMaps
    from rapnet.calib.report import build_report, plot_report, save_report_json
    from rapnet.io.calibration import save_calibration
    from rapnet.io.camera_info import save_stereo_camera_info

    board = Board.parse(args.board, args.square)
    opts = CalibrationOptions(corner_method=args.method, alpha=args.alpha, rational=args.rational)
    lp, left = read_views(args.left)
    rp, right = read_views(args.right)
    names = view_names(lp)
    det = detect_views(left, right, board, names=names, method=opts.corner_method, progress=True)
    res = calibrate_stereo(det, board, opts, drop_outliers=args.drop_outliers)
    rep = build_report(res)
    print(rep.format_table())
    save_calibration(args.out, res.calib)
    print(f"rig written to {args.out}")
    if args.ros_dir:
        d = Path(args.ros_dir)
        save_stereo_camera_info(d / "left.yaml", d / "right.yaml", res.calib)
        print(f"camera_info written to {d / 'left.yaml'} and {d / 'right.yaml'}")
    if args.report:
        save_report_json(args.report, rep)
        print(f"report written to {args.report}")
    used = [names.index(n) for n in res.names]
    if args.photometric:
        corr = fit_from_board_views([left[i] for i in used], [right[i] for i in used],
                                    res.corners_left, res.corners_right, board)
        save_photometric(args.photometric, corr)
        print(f"photometric: left = {corr.gain[0]:.3f} * right + {corr.offset[0]:.1f}; written to {args.photometric}")
    if args.plot:
        rect = CvRectifier(RectificationMaps.from_calibration(res.calib)).rectify_images(left[used[0]], right[used[0]])
        plot_report(args.plot, res, rect)
        print(f"picture written to {args.plot}")
    return 0
