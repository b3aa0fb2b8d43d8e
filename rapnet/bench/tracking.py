"""Tracker cost per box at 640x480: CSRT against KCF on a rendered bin moving 1 px a frame.

    python -m rapnet.bench.tracking [--scene rapnet/data/bin_scene/000000] [--frames 30] [--json OUT]
        [--detector onnx:bricks --redetect-every 10]

The left view of a rendered bin is shifted by ``(dx, dy)`` pixels per frame (integer
shifts, border replicated: no resampling blur); one tracker per ground-truth brick box
(bricks with at least ``--min-pixels`` visible pixels) is started on frame 0 and updated
on every later frame. Reported per tracker kind: milliseconds per box per frame (median
and 90th percentile over frames of the frame's total divided by the boxes), the time to
start a tracker, the share of updates reporting success, and the mean / max error of
the box's top-left corner against the true shift (pixels). With ``--detector`` the same
sequence also runs through :class:`~rapnet.perception.track.MultiTracker` (detect on frame 0,
track, re-detect on schedule) and the stage times per frame are reported. The machine is
shared: the output shows the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["shifted", "tracker_cost", "tracking_cost", "main"]

DEFAULT_SCENE = Path(__file__).resolve().parents[1] / "data" / "bin_scene" / "000000"


def shifted(image: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """``image`` moved by (dx, dy) pixels (content at x appears at x + dx), edges replicated."""
    H, W = image.shape[:2]
    ys = np.clip(np.arange(H) - dy, 0, H - 1)
    xs = np.clip(np.arange(W) - dx, 0, W - 1)
    return np.ascontiguousarray(image[ys][:, xs])


def tracker_cost(image: np.ndarray, boxes: list, kind: str, frames: int = 30, step: tuple[int, int] = (1, 1)) -> dict:
    """Time ``kind`` trackers on ``boxes`` ((x, y, w, h) tuples) over a shifted sequence."""
    from rapnet.perception.track import create_tracker

    seq = [shifted(image, step[0] * k, step[1] * k) for k in range(frames + 1)]
    t0 = time.perf_counter()
    trackers = []
    for b in boxes:
        t = create_tracker(kind)
        t.init(seq[0], tuple(int(v) for v in b))
        trackers.append(t)
    init_s = (time.perf_counter() - t0) / len(boxes)
    per_box, oks, errs = [], 0, []
    for k in range(1, frames + 1):
        t0 = time.perf_counter()
        res = [t.update(seq[k]) for t in trackers]
        per_box.append((time.perf_counter() - t0) / len(boxes))
        for (ok, r), b in zip(res, boxes):
            oks += bool(ok)
            if ok:
                errs.append(np.hypot(r[0] - b[0] - step[0] * k, r[1] - b[1] - step[1] * k))
    return {"tracker": kind, "boxes": len(boxes), "frames": frames,
            "ms_per_box_median": 1e3 * float(np.median(per_box)),
            "ms_per_box_p90": 1e3 * float(np.percentile(per_box, 90)),
            "init_ms_per_box": 1e3 * init_s, "success": oks / (frames * len(boxes)),
            "mean_err_px": float(np.mean(errs)) if errs else float("nan"),
            "max_err_px": float(np.max(errs)) if errs else float("nan")}


def tracking_cost(image: np.ndarray, detector, kind: str, frames: int = 30, redetect_every: int = 10,
                  step: tuple[int, int] = (1, 1)) -> dict:
    """:class:`~rapnet.perception.track.MultiTracker` with ``detector`` over the shifted
    sequence: mean seconds per frame of each stage, and how many ids survived."""
    from rapnet.perception.track import MultiTracker, TrackConfig
    from rapnet.perception.types import Status

    mt = MultiTracker(detector, TrackConfig(tracker=kind, redetect_every=redetect_every))
    first = mt.update(image)
    ids0 = {t.id for t in first.targets}
    for k in range(1, frames + 1):
        last = mt.update(shifted(image, step[0] * k, step[1] * k))
    later = mt.history[1:]
    tracked = [h for h in later if not h.redetect_s]
    return {"tracker": kind, "redetect_every": redetect_every, "frames": frames, "targets_first": len(ids0),
            "ids_kept_ok": sum(t.id in ids0 and t.status == Status.OK for t in last.targets),
            "new_ids": sum(t.id not in ids0 for t in last.targets),
            "detect_ms": 1e3 * first.timings.detect_s,
            "track_ms_per_frame": 1e3 * float(np.mean([h.track_s for h in later])),
            "redetect_ms": 1e3 * float(np.mean([h.redetect_s for h in later if h.redetect_s] or [np.nan])),
            "redetects": sum(bool(h.redetect_s) for h in later),
            "frame_ms_tracking_only": 1e3 * float(np.mean([h.total_s for h in tracked] or [np.nan])),
            "frame_ms_mean": 1e3 * float(np.mean([h.total_s for h in later]))}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default=str(DEFAULT_SCENE), help="a rendered bin sample (default: the bundled one)")
    p.add_argument("--frames", type=int, default=30)
    p.add_argument("--min-pixels", type=int, default=60)
    p.add_argument("--kinds", default="kcf,csrt")
    p.add_argument("--threads", type=int, default=1, help="OpenCV threads (default 1)")
    p.add_argument("--detector", help="also run detect + track with this detector (e.g. onnx:bricks)")
    p.add_argument("--redetect-every", type=int, default=10)
    p.add_argument("--json", help="write the results here")
    args = p.parse_args(argv)

    import cv2

    from rapnet.errors import RapnetError
    from rapnet.io.images import read_image
    from rapnet.perception.evaluate import ground_truth

    cv2.setNumThreads(args.threads)
    try:
        img = read_image(Path(args.scene) / "left.png")
        boxes = [(g.box.x, g.box.y, g.box.w, g.box.h) for g in ground_truth(args.scene, args.min_pixels)]
        rows = [tracker_cost(img, boxes, k.strip(), args.frames) for k in args.kinds.split(",")]
        pipe = []
        if args.detector:
            from rapnet.perception.registry import build_detector

            det = build_detector(args.detector)
            pipe = [tracking_cost(img, det, k.strip(), args.frames, args.redetect_every) for k in args.kinds.split(",")]
    except RapnetError as exc:
        print(f"bench tracking: error: {exc}", file=sys.stderr)
        return 1
    print(f"{img.shape[1]}x{img.shape[0]}, {len(boxes)} brick boxes, {args.frames} frames shifted (1, 1) px each, "
          f"cv2 threads {args.threads}, load {os.getloadavg()[0]:.2f}")
    print("| tracker | ms/box/frame median | p90 | init ms/box | success | mean / max corner error px |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['tracker']} | {r['ms_per_box_median']:.2f} | {r['ms_per_box_p90']:.2f} | {r['init_ms_per_box']:.2f} | "
              f"{100 * r['success']:.1f} % | {r['mean_err_px']:.2f} / {r['max_err_px']:.2f} |")
    if pipe:
        print(f"\ndetect + track with {args.detector}, re-detection every {args.redetect_every} frames:")
        print("| tracker | first detect ms | track ms/frame | re-detect ms | frame ms (tracking only / mean) | targets | ids kept OK | new ids |")
        print("|---|---|---|---|---|---|---|---|")
        for r in pipe:
            print(f"| {r['tracker']} | {r['detect_ms']:.0f} | {r['track_ms_per_frame']:.1f} | {r['redetect_ms']:.0f} | "
                  f"{r['frame_ms_tracking_only']:.1f} / {r['frame_ms_mean']:.1f} | {r['targets_first']} | "
                  f"{r['ids_kept_ok']} | {r['new_ids']} |")
    if args.json:
        from rapnet.io.atomic import atomic_write_text

        atomic_write_text(args.json, json.dumps({"scene": args.scene, "rows": rows, "pipeline": pipe}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
