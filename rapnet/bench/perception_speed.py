"""Per-frame perception time with tracking and ROI stereo of up to N targets, stage by stage.

    python -m rapnet.bench.perception_speed [--method A,B] [--targets 10] [--frames 20] [--json OUT]

One capture of the simulated cell (640x480, ``--bricks`` in the tray, its known tray) is detected once (full-frame
detection disparity + colour/shape detection: the ``detect`` stage of frame 0); then the
pair moves by one pixel a frame (both views alike, so disparities stay), each of up to
``--targets`` located bricks is followed by a KCF tracker (``track``), and every tracked box
is matched by ROI stereo over the reachable depths with each preset (``roi_stereo``) and
located (``localise``). Medians over the tracked frames, milliseconds; every method sees
the same frames in the same run. The machine is shared: the output shows the load average.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np

__all__ = ["perception_speed", "main"]


def _shift(img: np.ndarray, k: int) -> np.ndarray:
    from rapnet.bench.tracking import shifted

    return shifted(img, k, 0)


def perception_speed(methods, targets: int = 10, frames: int = 20, seed: int = 2611, bricks: int = 14) -> dict:
    """Stage timings per method (see the module docstring); JSON-ready."""
    from rapnet.perception.config import load_perception_config
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.perception.track import create_tracker
    from rapnet.perception.workspace import Workspace
    from rapnet.roi import Box
    from rapnet.sim import SimCell

    with SimCell(seed=seed, bricks=bricks) as sim:
        pair = sim.capture()
        T, ws, calib = sim.cell.T_base_cam, Workspace.from_cell(sim.cell), sim.rig.calibration()
    out = {"frames": frames, "targets": targets, "seed": seed, "bricks": bricks, "size": list(pair.left.shape[1::-1]), "methods": {}}
    for method in methods:
        loc = BrickLocator(load_perception_config(), calib, method=method, T_base_cam=T, workspace=ws)
        t0 = time.perf_counter()
        first = loc.locate(pair.left, pair.right)
        detect_ms = 1000 * (time.perf_counter() - t0)
        dets = [t.detection for t in first.targets if t.ok][:targets]
        trackers = []
        for d in dets:
            tr = create_tracker("kcf")
            tr.init(pair.left, (d.box.x, d.box.y, d.box.w, d.box.h))
            trackers.append(tr)
        stages = {"track": [], "roi_stereo": [], "localise": [], "total": []}
        located = []
        for k in range(1, frames + 1):
            L, R = _shift(pair.left, k), _shift(pair.right, k)
            t1 = time.perf_counter()
            boxes = [tr.update(L) for tr in trackers]
            t2 = time.perf_counter()
            roi_ms, n_ok = 0.0, 0
            for d, (ok, (x, y, w, h)) in zip(dets, boxes):
                if not ok:
                    continue
                dx, dy = int(round(x)) - d.box.x, int(round(y)) - d.box.y
                mask = np.roll(d.mask, (dy, dx), axis=(0, 1))
                x0, y0 = max(0, d.box.x + dx), max(0, d.box.y + dy)
                box = Box(x0, y0, min(L.shape[1], d.box.x + dx + d.box.w) - x0, min(L.shape[0], d.box.y + dy + d.box.h) - y0)
                t = loc.localise(0, dataclasses.replace(d, box=box, mask=mask), L, R, first.floor)
                roi_ms += t.extra.get("roi_ms", 0.0)
                n_ok += t.ok
            t3 = time.perf_counter()
            stages["track"].append(1000 * (t2 - t1))
            stages["roi_stereo"].append(roi_ms)
            stages["localise"].append(1000 * (t3 - t2) - roi_ms)
            stages["total"].append(1000 * (t3 - t1))
            located.append(n_ok)
        out["methods"][method] = {"detect_ms_first_frame": round(detect_ms, 1), "tracked_targets": len(dets),
                                  "located_per_frame": float(np.median(located)),
                                  **{f"{k}_ms": round(float(np.median(v)), 1) for k, v in stages.items()}}
    out["load_average"] = [round(v, 2) for v in os.getloadavg()]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rapnet.bench.perception_speed", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--method", default="sad,census-sgm,luo-onnx-roi")
    ap.add_argument("--targets", type=int, default=10)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--seed", type=int, default=2611)
    ap.add_argument("--bricks", type=int, default=14)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    res = perception_speed([m.strip() for m in a.method.split(",") if m.strip()], a.targets, a.frames, a.seed, a.bricks)
    print(f"per frame, {res['size'][0]}x{res['size'][1]}, median of {a.frames} tracked frames (ms); load {res['load_average']}")
    print(f"{'method':<14} {'detect (frame 0)':>16} {'targets':>7} {'track':>7} {'roi stereo':>10} {'localise':>8} {'total':>7}")
    for m, r in res["methods"].items():
        print(f"{m:<14} {r['detect_ms_first_frame']:>16.0f} {r['tracked_targets']:>7} {r['track_ms']:>7.1f} "
              f"{r['roi_stereo_ms']:>10.1f} {r['localise_ms']:>8.1f} {r['total_ms']:>7.1f}")
    if a.json:
        from rapnet.io.atomic import atomic_write_text

        atomic_write_text(a.json, json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
