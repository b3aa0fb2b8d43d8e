"""``rapnet track``: detect bricks once, follow them over a sequence, re-detect when needed."""

from __future__ import annotations

import argparse

__all__ = ["register", "run", "read_frames", "draw_targets"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "track",
        help="detect bricks in the first frame and follow them (CSRT/KCF) over a sequence",
        description=(
            "Run a detector (--detector, e.g. onnx:bricks or onnx:/path/model.onnx) on the first "
            "left image, follow each brick with its own OpenCV tracker keeping its id, and "
            "re-detect on tracker loss, drift and every --redetect-every frames (settings: "
            "rapnet/configs/track/default.yaml). Writes one JSON "
            "line per frame (targets with id, box, colour, status; seconds per stage) and, with "
            "--overlay, the frames with their boxes (a video for .mp4/.avi, else PNGs in a folder)."
        ),
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--images", nargs="+", metavar="IMG", help="left images in order (or one quoted glob)")
    src.add_argument("--video", metavar="FILE", help="a video of the left camera")
    p.add_argument("--detector", default="onnx:bricks", help="detector name (default onnx:bricks)")
    p.add_argument("--config", default="default", metavar="NAME|FILE.yaml",
                   help="tracking config in rapnet/configs/track/ or a YAML file (default: default)")
    p.add_argument("--tracker", choices=["kcf", "csrt"], help="override the config's tracker")
    p.add_argument("--redetect-every", type=int, help="override: frames between re-detections (0: on loss/drift only)")
    p.add_argument("--max-frames", type=int, default=0, help="stop after this many frames (0: all)")
    p.add_argument("--out", required=True, metavar="TRACKS.jsonl", help="per-frame results, JSON lines")
    p.add_argument("--overlay", metavar="OUT.mp4|DIR", help="frames with boxes and ids drawn")
    p.add_argument("--fps", type=float, default=15.0, help="frame rate of an overlay video (default 15)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def read_frames(images=None, video=None, max_frames: int = 0):
    """Yield (name, BGR uint8 frame) from image files (a glob is expanded) or a video."""
    import glob

    import cv2

    from rapnet.errors import FormatError
    from rapnet.io.images import read_image

    if video is not None:
        cap = cv2.VideoCapture(str(video))
        if not cap.isOpened():
            raise FormatError(f"cannot open video {video} (missing, or a codec OpenCV lacks)")
        n = 0
        try:
            while not max_frames or n < max_frames:
                ok, frame = cap.read()
                if not ok:
                    break
                yield f"{video}#{n}", frame
                n += 1
        finally:
            cap.release()
        if n == 0:
            raise FormatError(f"{video}: no frames could be read")
        return
    paths = sorted(glob.glob(images[0])) if len(images) == 1 and any(c in images[0] for c in "*?[") else list(images)
    if not paths:
        raise FormatError(f"no images match {images[0]!r}")
    for p in paths[: max_frames or None]:
        img = read_image(p)
        yield p, img if img.ndim == 3 else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)


def draw_targets(frame, targets):
    """A copy of ``frame`` with each target's box and ``id colour`` (green OK, red otherwise)."""
    import cv2

    from rapnet.perception.types import Status

    out = frame.copy()
    for t in targets:
        b = t.detection.box
        c = (0, 220, 0) if t.status == Status.OK else (0, 0, 255)
        cv2.rectangle(out, (b.x, b.y), (b.x + b.w - 1, b.y + b.h - 1), c, 1)
        cv2.putText(out, f"{t.id} {t.detection.colour}", (b.x, max(8, b.y - 2)), cv2.FONT_HERSHEY_PLAIN, 0.7, c, 1)
    return out


def _row(name: str, frame) -> dict:
    import dataclasses

    tm = frame.timings
    return {"frame": tm.frame, "image": name, "timings": {**dataclasses.asdict(tm), "total_s": tm.total_s},
            "targets": [{"id": t.id, "box": [t.detection.box.x, t.detection.box.y, t.detection.box.w, t.detection.box.h],
                         "colour": t.detection.colour, "size": t.detection.size, "score": round(t.detection.score, 4),
                         "status": t.status.value, "reason": t.reason, "source": t.extra.get("source")}
                        for t in frame.targets]}


def run(args: argparse.Namespace) -> int:
    import json
    from collections import Counter
    from pathlib import Path

    import cv2
    import numpy as np
    from tqdm import tqdm

    from rapnet.errors import ConfigError
    from rapnet.io.atomic import atomic_path
    from rapnet.perception.registry import build_detector
    from rapnet.perception.track import MultiTracker, load_track_config

    if args.max_frames < 0:
        raise ConfigError("--max-frames must be >= 0")
    cfg = load_track_config(args.config, tracker=args.tracker, redetect_every=args.redetect_every)
    mt = MultiTracker(build_detector(args.detector), cfg)
    overlay, writer = (Path(args.overlay) if args.overlay else None), None
    video_out = overlay is not None and overlay.suffix.lower() in (".mp4", ".avi")
    n = 0
    with atomic_path(args.out) as tmp, open(tmp, "w") as fh:
        frames = read_frames(args.images, args.video, args.max_frames)
        for name, img in tqdm(frames, desc="track", unit="frame", disable=args.no_progress):
            f = mt.update(img)
            fh.write(json.dumps(_row(name, f)) + "\n")
            n += 1
            if overlay is not None:
                pic = draw_targets(img, f.targets)
                if video_out:
                    if writer is None:
                        overlay.parent.mkdir(parents=True, exist_ok=True)
                        fourcc = cv2.VideoWriter_fourcc(*("mp4v" if overlay.suffix.lower() == ".mp4" else "MJPG"))
                        writer = cv2.VideoWriter(str(overlay), fourcc, args.fps, (img.shape[1], img.shape[0]))
                    writer.write(pic)
                else:
                    overlay.mkdir(parents=True, exist_ok=True)
                    cv2.imwrite(str(overlay / f"{f.timings.frame:06d}.png"), pic)
    if writer is not None:
        writer.release()
    h = mt.history
    later = h[1:] or h
    reasons = Counter(x.redetect_reason for x in h if x.redetect_reason)
    print(f"{n} frames, {len(mt.targets)} targets at the end (ids up to {max((t.id for t in mt.targets), default=0)}); "
          f"first detection {1e3 * h[0].detect_s:.0f} ms, tracking {1e3 * np.mean([x.track_s for x in later]):.1f} ms/frame, "
          f"re-detections {dict(reasons) or 0}; results in {args.out}")
    return 0
