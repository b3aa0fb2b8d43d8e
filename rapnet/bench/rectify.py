"""Benchmark of pair rectification: cv2.remap on numpy vs kornia remap on tensors.

Run::

    python -m rapnet.bench.rectify --size 640x480 --repeat 30 [--threads 2] [--batch 4] [--device cuda] [--json out.json]

The rig is the synthetic one of :mod:`rapnet.calib.synthetic` scaled to the size asked
(distorted, toed-in cameras, so the maps are not trivial). Times are per *pair* (both
images), median of ``repeat`` runs after a warm-up; the maps are computed once and
their cost is reported apart. The cv2 path runs on uint8 frames (float maps, and fixed-point maps)
and on float32 frames; the
kornia path on (B, C, H, W) float32 and float64 tensors. Also reported: the largest
difference between the two paths on float32 frames of a rendered board (grey levels).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Callable

import numpy as np

__all__ = ["bench_rectification", "main"]


def _median_time(fn: Callable[[], object], repeat: int) -> float:
    fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def bench_rectification(width: int = 640, height: int = 480, channels: int = 3, repeat: int = 20,
                        batch: int = 1, threads: int | None = None, device: str = "cpu") -> dict:
    """Time both rectification paths on one frame size.

    Returns:
        dict of milliseconds per pair (``maps_ms`` once; ``cv2_uint8_ms``,
        ``cv2_float32_ms``, ``kornia_float32_ms``, ``kornia_float64_ms``; for
        ``batch`` > 1 ``kornia_float32_batch_ms`` per pair in a batch), and
        ``max_diff_float32`` / ``max_diff_float64`` (grey levels, kornia vs cv2).
    """
    import cv2
    import torch

    from rapnet.calib.corners import Board
    from rapnet.calib.rectify import CvRectifier, KorniaRectifier, RectificationMaps
    from rapnet.calib.synthetic import SyntheticRig, pixel_rays, random_board_poses, render_board_view

    if threads:
        torch.set_num_threads(threads)
        cv2.setNumThreads(threads)
    rig = SyntheticRig.default(width, height)
    board = Board(9, 6, 0.02 * width / 320)
    t0 = time.perf_counter()
    maps = RectificationMaps.from_calibration(rig.calib)
    maps_ms = (time.perf_counter() - t0) * 1000
    rng = np.random.default_rng(0)
    (rv, tv), = random_board_poses(rig, board, 1, rng, z_range=(0.3, 0.55))
    R_cb = cv2.Rodrigues(np.asarray(rv).reshape(3, 1))[0]
    c = rig.calib
    left = render_board_view(pixel_rays(c.K1, c.D1, c.image_size, 2), R_cb, tv, board, rng=rng)
    right = render_board_view(pixel_rays(c.K2, c.D2, c.image_size, 2), c.R @ R_cb, c.R @ tv + c.T, board, rng=rng)
    if channels == 3:
        left, right = cv2.cvtColor(left, cv2.COLOR_GRAY2BGR), cv2.cvtColor(right, cv2.COLOR_GRAY2BGR)
    lf, rf = left.astype(np.float32), right.astype(np.float32)
    cv = CvRectifier(maps)
    cv_fixed = CvRectifier(maps, fixed_point=True)
    k32 = KorniaRectifier(maps, device=device, dtype=torch.float32)
    k64 = KorniaRectifier(maps, device=device, dtype=torch.float64)
    sync = torch.cuda.synchronize if str(device).startswith("cuda") else (lambda: None)

    def tensor(a, dtype, b=1):
        a = a[:, :, None] if a.ndim == 2 else a
        t = torch.from_numpy(np.ascontiguousarray(a.transpose(2, 0, 1)))[None].to(dtype).repeat(b, 1, 1, 1)
        return t.to(device)

    def synced(fn):
        return lambda: (fn(), sync())

    tl32, tr32 = tensor(lf, torch.float32), tensor(rf, torch.float32)
    tl64, tr64 = tensor(lf, torch.float64), tensor(rf, torch.float64)
    out = {"size": f"{width}x{height}", "channels": channels, "repeat": repeat, "device": str(device),
           "torch_threads": torch.get_num_threads(), "maps_ms": maps_ms}
    with torch.inference_mode():
        out["cv2_uint8_ms"] = _median_time(lambda: cv.rectify_images(left, right), repeat) * 1000
        out["cv2_uint8_fixed_point_ms"] = _median_time(lambda: cv_fixed.rectify_images(left, right), repeat) * 1000
        out["cv2_float32_ms"] = _median_time(lambda: cv.rectify_images(lf, rf), repeat) * 1000
        out["kornia_float32_ms"] = _median_time(synced(lambda: k32(tl32, tr32)), repeat) * 1000
        out["kornia_float64_ms"] = _median_time(synced(lambda: k64(tl64, tr64)), repeat) * 1000
        if batch > 1:
            bl, br = tensor(lf, torch.float32, batch), tensor(rf, torch.float32, batch)
            out["batch"] = batch
            out["kornia_float32_batch_ms"] = _median_time(synced(lambda: k32(bl, br)), repeat) * 1000 / batch
        ref_l, ref_r = cv.rectify_images(lf, rf)
        for name, kr in (("float32", k32), ("float64", k64)):
            p = kr.rectify_pair(lf, rf)
            out[f"max_diff_{name}"] = float(max(np.abs(p.left - ref_l).max(), np.abs(p.right - ref_r).max()))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rapnet.bench.rectify", description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="640x480", help="WIDTHxHEIGHT")
    ap.add_argument("--channels", type=int, default=3, choices=[1, 3])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--batch", type=int, default=1, help="also time a kornia batch of this many pairs")
    ap.add_argument("--threads", type=int, help="torch and OpenCV threads")
    ap.add_argument("--device", default="cpu", help="torch device of the kornia path (cpu, cuda)")
    ap.add_argument("--json", help="also write the numbers as JSON (atomic)")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    res = bench_rectification(w, h, args.channels, args.repeat, args.batch, args.threads, args.device)
    print(f"rectification of a {res['size']} pair ({res['channels']} channels, median of {res['repeat']}, "
          f"kornia on {res['device']}, torch threads {res['torch_threads']}):")
    for k, v in res.items():
        if k.endswith("_ms"):
            print(f"  {k[:-3]:<26} {v:8.2f} ms")
    print(f"  kornia vs cv2 max |diff|: float32 {res['max_diff_float32']:.2e}, "
          f"float64 {res['max_diff_float64']:.2e} grey levels")
    if args.json:
        from rapnet.io.atomic import atomic_write_text

        atomic_write_text(args.json, json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
