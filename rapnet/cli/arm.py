"""``rapnet arm``: the arm's reach, its kinematics, hand-eye, pick plans, the Dobot emulator.

Millimetres and degrees at this edge; metres and radians inside. Examples::

    rapnet arm workspace --plot ws.png
    rapnet arm ik 250 40 20 --yaw 30
    rapnet arm fk 10 45 40 0
    rapnet arm handeye --pairs pairs.csv --out T_base_cam.yaml --ransac 3
    rapnet arm handeye --sim --points 12 --seed 0 --out T_base_cam.yaml --check
    rapnet arm plan --targets targets.json
    rapnet arm emulate
"""

from __future__ import annotations

import argparse
import math

__all__ = ["register"]


def _common(p) -> None:
    p.add_argument("--cell", help="cell config (default: the shipped configs/arm/cell.yaml; it names the arm)")
    p.add_argument("--tool", help="tool of the arm model (default: its default tool)")


def register(subparsers) -> None:
    p = subparsers.add_parser("arm", help="arm reach, IK/FK, hand-eye, pick plans, Dobot emulator")
    sub = p.add_subparsers(dest="arm_command", metavar="ACTION")
    fmt = argparse.ArgumentDefaultsHelpFormatter

    ws = sub.add_parser("workspace", help="reachable annulus per height; tray and bins coverage", formatter_class=fmt)
    _common(ws)
    ws.add_argument("--heights", help="tool heights in mm, comma separated (default: tray floor, place, safe)")
    ws.add_argument("--plot", help="write a picture of the r-z reach and the cell from above (PNG/PDF/SVG)")
    ws.add_argument("--check", type=int, default=0, metavar="N",
                    help="also measure FK(IK(FK(q))) over N random in-limit joint samples")
    ws.set_defaults(func=run_workspace)

    ik = sub.add_parser("ik", help="joint angles for a tool point (base frame, mm)", formatter_class=fmt)
    _common(ik)
    for a in ("x", "y", "z"):
        ik.add_argument(a, type=float, help=f"{a}, mm")
    ik.add_argument("--yaw", type=float, default=0.0, help="tool yaw, degrees")
    ik.add_argument("--period", type=float, help="yaw symmetry, degrees (180 for a brick, 90 for a square one)")
    ik.set_defaults(func=run_ik)

    fk = sub.add_parser("fk", help="tool point for joint angles (degrees)", formatter_class=fmt)
    _common(fk)
    for j in ("base", "rear_arm", "forearm", "wrist"):
        fk.add_argument(j, type=float, help=f"{j}, degrees")
    fk.set_defaults(func=run_fk)

    he = sub.add_parser(
        "handeye", help="fit T_base_cam from point pairs (CSV, mm) or by the simulated cell's marker",
        formatter_class=argparse.RawDescriptionHelpFormatter, description=(
            "Fit where the fixed camera stands in the base frame (T_base_cam).\n\n"
            "--pairs: from a CSV of base/camera point pairs (mm).\n"
            "--sim: the simulated cell calibrates itself: the arm drives its tool marker (marker_mm in the\n"
            "  arm config) to N spread points over the tray, the cameras locate it, the fit is scored\n"
            "  against the simulated mount.\n\n"
            "Use the written file: set `T_base_cam: <file>` in a cell config (a copy of\n"
            "configs/arm/cell_sim.yaml), then `rapnet pick --cell <that config>` or SimCell(cell=...)\n"
            "picks with the calibrated mount instead of the true one."))
    src = he.add_mutually_exclusive_group(required=True)
    src.add_argument("--pairs", help="CSV with x_base,y_base,z_base,x_cam,y_cam,z_cam (mm)")
    src.add_argument("--sim", action="store_true", help="calibrate the simulated cell from its arm's marker")
    he.add_argument("--out", required=True, help="T_base_cam YAML to write (the cell's T_base_cam key reads it)")
    he.add_argument("--ransac", type=float, metavar="MM",
                    help="reject pairs whose residual exceeds this (mm); --sim default 2")
    he.add_argument("--min-thickness", type=float, default=10.0, help="refuse point sets flatter than this, mm RMS (default 10)")
    he.add_argument("--points", type=int, default=12, metavar="N", help="--sim: points to drive to, >= 6 (default 12)")
    he.add_argument("--seed", type=int, default=0, help="--sim: scene seed (also shifts the points) (default 0)")
    he.add_argument("--size", default="640x480", metavar="WxH", help="--sim: image size of the cameras (default 640x480)")
    he.add_argument("--cell", help="--sim: cell config (default: configs/arm/cell_sim.yaml)")
    he.add_argument("--save-pairs", metavar="CSV", help="--sim: also write the located pairs (mm) for --pairs")
    he.add_argument("--write-cell", metavar="YAML",
                    help="--sim: also write a cell config (a copy of --cell) whose T_base_cam is --out")
    he.add_argument("--check", action="store_true",
                    help="--sim: exit 1 unless the fit is within --max-deg and --max-mm of the true mount")
    he.add_argument("--max-deg", type=float, default=0.5, help="--check: largest rotation error, degrees (default 0.5)")
    he.add_argument("--max-mm", type=float, default=3.0, help="--check: largest translation error, mm (default 3)")
    he.set_defaults(func=run_handeye)

    pl = sub.add_parser("plan", help="pick table (waypoints, joints, cycle time) for located targets",
                        formatter_class=fmt)
    _common(pl)
    pl.add_argument("--targets", required=True, help="JSON from `rapnet locate --json` (base-frame positions)")
    pl.add_argument("--planner", help="planner config (default: configs/arm/planner.yaml)")
    pl.add_argument("--strict", action="store_true", help="fail on the first unreachable pick")
    pl.set_defaults(func=run_plan)

    em = sub.add_parser("emulate", help="run a byte-level Dobot Magician emulator on a pseudo-terminal",
                        formatter_class=fmt)
    em.add_argument("--time-scale", type=float, default=1.0, help="multiplies every motion's duration")
    em.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    em.set_defaults(func=run_emulate)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _cell(args):
    from rapnet.arm.cell import load_cell

    return load_cell(args.cell)


def run_workspace(args) -> int:
    import numpy as np

    from rapnet.arm.workspace import plot_workspace, reach_at_height, reachable_rz

    cell = _cell(args)
    arm = cell.arm
    if args.heights:
        try:
            heights = [float(h) / 1000 for h in args.heights.split(",")]
        except ValueError:
            from rapnet.errors import ValueRangeError

            raise ValueRangeError(f"--heights needs numbers in mm, comma separated, got {args.heights!r}") from None
    else:
        heights = [float(cell.tray_centre[2]), cell.place_height, cell.safe_height]
    b = arm.joints[0]
    print(f"{arm.name}, tool {args.tool or arm.default_tool}: base turns {math.degrees(b.lo):.0f}..{math.degrees(b.hi):.0f} deg")
    print(f"{'z (mm)':>8}  reachable r (mm from the base axis)")
    for h in heights:
        iv = reach_at_height(arm, h, args.tool)
        print(f"{h * 1000:8.1f}  " + (", ".join(f"{lo * 1000:.1f}..{hi * 1000:.1f}" for lo, hi in iv) or "none"))
    # how much of the tray floor and which bins the tool reaches
    c, s = cell.tray_centre, cell.tray_inner
    xs = np.linspace(c[0] - s[0] / 2, c[0] + s[0] / 2, 61)
    ys = np.linspace(c[1] - s[1] / 2, c[1] + s[1] / 2, 61)
    X, Y = np.meshgrid(xs, ys)
    ang = np.arctan2(Y, X)
    inside = (ang >= b.lo) & (ang <= b.hi)
    for label, z in (("tray floor", c[2]), ("tray floor + 10 mm", c[2] + 0.01)):
        ok = reachable_rz(arm, np.hypot(X, Y), z, args.tool) & inside
        print(f"{label}: {100 * ok.mean():.1f}% of the tray reachable")
    for bn in cell.bins:
        p = bn.centre + [0, 0, cell.place_height]
        r, a = math.hypot(p[0], p[1]), math.atan2(p[1], p[0])
        ok = bool(reachable_rz(arm, r, p[2], args.tool)) and b.lo <= a <= b.hi
        print(f"bin {bn.name:<8} at ({p[0] * 1000:.0f}, {p[1] * 1000:.0f}) mm: place point "
              f"{'reachable' if ok else 'NOT reachable'}")
    if args.check > 0:
        _round_trip(arm, args.check, args.tool)
    if args.plot:
        plot_workspace(args.plot, arm, cell, tool=args.tool, heights=heights)
        print(f"plot written to {args.plot}")
    return 0


def _round_trip(arm, n: int, tool) -> None:
    """Print the worst FK(IK(p)) error over ``n`` uniform in-limit joint samples."""
    import numpy as np
    from tqdm import tqdm

    from rapnet.arm.kinematics import fk, ik, wrap_yaw

    rng = np.random.default_rng(0)
    lo, hi = [np.array([getattr(j, k) for j in arm.joints]) for k in ("lo", "hi")]
    worst_p = worst_y = 0.0
    for q in tqdm(rng.uniform(lo, hi, (n, 4)), desc="FK/IK round trip", unit="pose", mininterval=1.0, leave=False):
        p, yaw = fk(arm, q, tool=tool)
        p2, yaw2 = fk(arm, ik(arm, p, yaw, tool=tool), tool=tool)
        worst_p = max(worst_p, float(np.abs(p2 - p).max()))
        worst_y = max(worst_y, abs(wrap_yaw(yaw2 - yaw)))
    print(f"FK(IK(p)) over {n} random in-limit poses: max position error {worst_p * 1000:.3g} mm, "
          f"max yaw error {math.degrees(worst_y):.3g} deg (every pose found again)")


def run_ik(args) -> int:
    import numpy as np

    from rapnet.arm.kinematics import fk, ik

    arm = _cell(args).arm
    period = None if args.period is None else math.radians(args.period)
    q = ik(arm, np.array([args.x, args.y, args.z]) / 1000, math.radians(args.yaw), tool=args.tool, yaw_period=period)
    p, yaw = fk(arm, q, tool=args.tool)
    print("joints (deg): " + "  ".join(f"{j.name} {math.degrees(v):.3f}" for j, v in zip(arm.joints, q)))
    print(f"check: FK gives ({p[0] * 1000:.3f}, {p[1] * 1000:.3f}, {p[2] * 1000:.3f}) mm, yaw {math.degrees(yaw):.3f} deg")
    return 0


def run_fk(args) -> int:
    import sys

    from rapnet.arm.kinematics import check_joints, fk
    from rapnet.errors import UnreachableError

    arm = _cell(args).arm
    q = [math.radians(v) for v in (args.base, args.rear_arm, args.forearm, args.wrist)]
    p, yaw = fk(arm, q, tool=args.tool)
    print(f"tool point ({p[0] * 1000:.3f}, {p[1] * 1000:.3f}, {p[2] * 1000:.3f}) mm, yaw {math.degrees(yaw):.3f} deg")
    try:
        check_joints(arm, q)
    except UnreachableError as exc:
        print(f"rapnet arm fk: outside the limits, no driver would send it: {exc}", file=sys.stderr)
        return 1
    print("within every joint limit")
    return 0


def _print_fit(base, fit) -> None:
    print(f"{'pair':>4} {'x_base':>8} {'y_base':>8} {'z_base':>8} {'residual (mm)':>14}")
    for k, (b, r, ok) in enumerate(zip(base * 1000, fit.residuals * 1000, fit.inliers)):
        print(f"{k:4d} {b[0]:8.1f} {b[1]:8.1f} {b[2]:8.1f} {r:14.3f}{'' if ok else '  rejected'}")
    print(fit.summary())


def run_handeye(args) -> int:
    from rapnet.arm.handeye import fit_handeye, read_pairs_csv, write_transform

    if args.sim:
        return _run_handeye_sim(args)
    base, cam = read_pairs_csv(args.pairs)
    fit = fit_handeye(base, cam, ransac_threshold=None if args.ransac is None else args.ransac / 1000,
                      min_thickness=args.min_thickness / 1000)
    _print_fit(base, fit)
    write_transform(args.out, fit, note=f"fitted by rapnet arm handeye from {args.pairs}")
    print(f"T_base_cam written to {args.out}")
    return 0


def _sim_rig(size: str):
    from rapnet.errors import ValueRangeError
    from rapnet.render.rig import default_rig_path, load_rig

    try:
        w, h = (int(v) for v in size.lower().split("x"))
    except ValueError:
        raise ValueRangeError(f"--size needs WxH in pixels, e.g. 640x480, got {size!r}") from None
    rig = load_rig(default_rig_path())
    if (w, h) == (rig.width, rig.height):
        return rig
    if w * rig.height != h * rig.width or w < 64:
        raise ValueRangeError(f"--size {size}: keep the rig's aspect {rig.width}x{rig.height} (and >= 64 px wide)")
    return rig.resized(w, h)


def _write_cell(src, dst, transform) -> None:
    """Copy the cell config ``src`` to ``dst`` (comments kept), its ``arm`` and ``T_base_cam``
    made absolute paths, ``T_base_cam`` naming ``transform``."""
    import re
    from pathlib import Path

    from rapnet.arm.cell import load_cell
    from rapnet.io.atomic import atomic_write_text
    from rapnet.sim import default_sim_cell_path

    src = Path(src) if src else default_sim_cell_path()
    arm = re.search(r"^arm:\s*(\S+)", src.read_text(), re.M)
    arm_path = Path(arm.group(1)) if arm else Path("dobot_magician.yaml")
    arm_path = arm_path if arm_path.is_absolute() else (src.parent / arm_path).resolve()
    text = re.sub(r"^arm:.*$", f"arm: {arm_path}", src.read_text(), count=1, flags=re.M)
    text = re.sub(r"^camera_mount:.*$", "camera_mount: fixed", text, count=1, flags=re.M)
    text = re.sub(r"^T_base_cam:.*$", f"T_base_cam: {Path(transform).resolve()}   # by rapnet arm handeye --sim",
                  text, count=1, flags=re.M)
    atomic_write_text(dst, text)
    load_cell(dst)   # it must read back


def _run_handeye_sim(args) -> int:
    import sys

    from rapnet.arm.handeye import write_pairs_csv, write_transform
    from rapnet.arm.marker_handeye import sim_handeye
    from rapnet.errors import CalibrationError

    if args.points < 6:
        raise CalibrationError(f"--points: hand-eye needs at least 6 points, got {args.points}")
    ransac = 2.0 if args.ransac is None else args.ransac
    r = sim_handeye(n=args.points, seed=args.seed, rig=_sim_rig(args.size), cell=args.cell,
                    ransac_threshold=ransac / 1000, progress=True)
    for p, why in r.pairs.skipped:
        print(f"skipped ({p[0] * 1000:.0f}, {p[1] * 1000:.0f}, {p[2] * 1000:.0f}) mm: {why}")
    _print_fit(r.pairs.base, r.fit)
    print(f"against the simulated mount: rotation {r.rot_err_deg:.3f} deg, translation {r.trans_err_m * 1000:.2f} mm")
    write_transform(args.out, r.fit, note=f"rapnet arm handeye --sim --points {args.points} --seed {args.seed} "
                    f"--size {args.size}: error against the simulated mount {r.rot_err_deg:.3f} deg, "
                    f"{r.trans_err_m * 1000:.2f} mm")
    print(f"T_base_cam written to {args.out}")
    if args.write_cell:
        _write_cell(args.cell, args.write_cell, args.out)
        print(f"cell config written to {args.write_cell}: rapnet pick --cell {args.write_cell} uses the fit")
    if args.save_pairs:
        write_pairs_csv(args.save_pairs, r.pairs.base, r.pairs.cam)
        print(f"pairs written to {args.save_pairs}")
    if args.check and (r.rot_err_deg > args.max_deg or r.trans_err_m * 1000 > args.max_mm):
        print(f"rapnet arm handeye: check failed: {r.rot_err_deg:.3f} deg / {r.trans_err_m * 1000:.2f} mm exceeds "
              f"{args.max_deg} deg / {args.max_mm} mm", file=sys.stderr)
        return 1
    return 0


def run_plan(args) -> int:
    import json
    from pathlib import Path

    from rapnet.arm.planner import format_plan, load_planner_config, plan_picks, targets_from_records
    from rapnet.errors import FormatError

    p = Path(args.targets)
    if not p.is_file():
        raise FormatError(f"targets file {p} not found")
    try:
        records = json.loads(p.read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        raise FormatError(f"{p}: not valid JSON ({exc})") from None
    targets, skipped = targets_from_records(records)
    cell = _cell(args)
    plan = plan_picks(cell, targets, config=load_planner_config(args.planner), strict=args.strict)
    print(format_plan(plan))
    for name, why in skipped:
        print(f"not located {name}: {why}")
    return 0


def run_emulate(args) -> int:
    import time

    from rapnet.arm.dobot_emulator import DobotEmulator

    with DobotEmulator(time_scale=args.time_scale) as emu:
        print(f"Dobot emulator on {emu.port} (115200 8N1); Ctrl-C stops it", flush=True)
        t0 = time.monotonic()
        try:
            while args.seconds is None or time.monotonic() - t0 < args.seconds:
                time.sleep(0.1)
        except KeyboardInterrupt:
            pass
        print(f"{len(emu.received)} frame(s) received, {len(emu.errors)} bad", flush=True)
        for e in emu.errors[:20]:
            print(f"  {e}")
    return 0
