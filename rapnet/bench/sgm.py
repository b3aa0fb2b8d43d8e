"""Time SGM alone on a 640x480x128 census volume: libsgm vs the numba kernels, SGBM beside.

Run: ``python -m rapnet.bench.sgm [--reps 3]``. Prints the minimum and median of
interleaved runs (so a change of machine load hits every entry alike) after a warm-up
call of each (numba compilation excluded).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

__all__ = ["main"]


def _runs(height: int = 480, width: int = 640, ndisp: int = 128) -> dict:
    import cv2

    from rapnet.cost import compute_cost
    from rapnet.optim.sgm import sgm, sgm_scale, sgm_winners_int16

    rng = np.random.default_rng(0)
    img = cv2.GaussianBlur(rng.integers(0, 256, (height, width + 20), dtype=np.uint8), (3, 3), 0)
    left, right = img[:, :width], img[:, 20:width + 20]
    cv = compute_cost("census", left, right, 0, ndisp, window=5)
    scale = sgm_scale(24, 32)
    q = (np.where(np.isinf(cv.cost), 24, cv.cost) * scale).astype(np.int16)
    runs = {}
    try:
        import c_libsgm  # noqa: F401

        runs["libsgm 8 paths (float32)"] = lambda: sgm(cv, 8, 32, 8, backend="libsgm")
    except ImportError:
        pass
    runs["numba 8 paths, sgm() float32 in/out"] = lambda: sgm(cv, 8, 32, 8)
    runs["numba 4 paths, sgm() float32 in/out"] = lambda: sgm(cv, 8, 32, 4)
    runs["numba 8 paths, fused int16 + winners"] = lambda: sgm_winners_int16(q, 0, scale, 8, 32, 8)
    runs["numba 4 paths, fused int16 + winners"] = lambda: sgm_winners_int16(q, 0, scale, 8, 32, 4)
    sgbm = cv2.StereoSGBM_create(0, ndisp, 5, P1=8 * 25, P2=32 * 25, disp12MaxDiff=1, uniquenessRatio=10,
                                 speckleWindowSize=100, speckleRange=2, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    runs[f"OpenCV SGBM 3-way, whole run ({width}x{height}, {ndisp} disp)"] = lambda: sgbm.compute(left, right)
    return runs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=3)
    args = parser.parse_args(argv)
    runs = _runs()
    for f in runs.values():
        f()
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(args.reps):
        for k, f in runs.items():
            t = time.perf_counter()
            f()
            times[k].append(time.perf_counter() - t)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (shared machine: times are noisy)")
    for k, v in times.items():
        print(f"{k:60s} min {min(v):.3f} s  median {float(np.median(v)):.3f} s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
