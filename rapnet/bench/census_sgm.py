"""Per-stage timing of the fused census SGM on one pair, and whole runs beside OpenCV SGBM.

Run: ``python -m rapnet.bench.census_sgm --data DIR --scene Art [--reps 9]``.
Stages are single-threaded kernel calls timed in CPU time (``time.process_time``, so other
jobs on a shared machine disturb them less); whole runs of the census-sgm presets and
SGBM are interleaved and timed in wall and CPU time. Minimum (and median) of ``reps``
after a warm-up call, so numba compilation is not counted.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

__all__ = ["stage_times", "whole_runs", "main"]


def _cpu_ms(f, reps: int) -> float:
    f()
    best = float("inf")
    for _ in range(reps):
        t = time.process_time()
        f()
        best = min(best, time.process_time() - t)
    return best * 1e3


def stage_times(left: np.ndarray, right: np.ndarray, ndisp: int, reps: int = 9) -> dict[str, float]:
    """CPU milliseconds of each stage of census-sgm (7x7, P1 8, P2 32, gamma 20) on one pair."""
    from rapnet.io.images import to_gray_float
    from rapnet.fused import _kernels as K
    from rapnet.optim import border_fill, fill_holes, median_filter
    from rapnet.fused import census_codes, census_sgm_winners
    from rapnet.optim.sgm import sgm_scale

    L, R = to_gray_float(left), to_gray_float(right)
    H, W = L.shape
    Dp = K.pad_ndisp(ndisp)
    cl, cr = census_codes(L, (7, 7)), census_codes(R, (7, 7))
    rrev = np.ascontiguousarray(cr[:, :, ::-1])
    S, out = np.empty((H, W, Dp), np.int16), np.zeros((H, W, Dp), np.int16)
    disp, ri = np.empty((H, W), np.float32), np.empty((H, W), np.int32)
    sc = np.int16(sgm_scale(48, 32))
    args = (cl, rrev, L, 0, ndisp, sc, np.int16(48 * sc), np.int16(8 * sc), np.int16(32 * sc), np.float32(20))

    def sweep(eight: bool, mode: int) -> None:
        nd = 3 if eight else 1
        prev, pmin = np.full((2, nd, W, Dp + 2), 16000, np.int16), np.zeros((2, nd, W), np.int16)
        K.sweep_rows(*args, eight, True, 0, H, mode, 0, 0, S, prev, pmin, disp, ri, 1, np.float32(1))

    t = {"census transforms (both images)": _cpu_ms(lambda: (census_codes(L, (7, 7)), census_codes(R, (7, 7))), reps),
         "Hamming cost rows (whole image)": _cpu_ms(
             lambda: K.census_rows(cl, rrev, 0, ndisp, sc, np.int16(48 * sc), 0, H, out), reps),
         "sweep, 4 directions incl. costs (whole image)": _cpu_ms(lambda: sweep(True, 0), reps),
         "sweep, 2 directions incl. costs (whole image)": _cpu_ms(lambda: sweep(False, 0), reps)}
    t["other sweep's sums + winners + LR check (whole image)"] = (
        _cpu_ms(lambda: sweep(True, 1), reps) - t["sweep, 4 directions incl. costs (whole image)"])
    t["3-path sweep incl. costs and winners (whole image)"] = _cpu_ms(lambda: sweep(False, 2), reps)
    d, _ = census_sgm_winners(L, R, 0, ndisp, 7, 8, 32, 8, 20.0, L, "parabola", threads=1, lr_check=1.0)
    t["map steps: median, border fill, hole filling"] = _cpu_ms(
        lambda: fill_holes(border_fill(median_filter(d, 3), ndisp)), reps)
    return t


def whole_runs(left: np.ndarray, right: np.ndarray, ndisp: int, reps: int = 9,
               presets: tuple[str, ...] = ("census-sgm", "census-sgm4", "census-sgm3")) -> dict[str, dict]:
    """Wall and CPU ms (min, median) of SGBM 3-way and the presets, interleaved."""
    from rapnet.bench.peers import get_method
    from rapnet.stereo import StereoMatcher

    sgbm = get_method("opencv-sgbm")
    runs = {"opencv-sgbm": lambda: sgbm(left, right, ndisp)}
    for p in presets:
        m = StereoMatcher.from_preset(p)
        runs[p] = lambda m=m: m.compute(left, right, 0, ndisp)
    for f in runs.values():
        f()
    wall = {k: [] for k in runs}
    cpu = {k: [] for k in runs}
    for _ in range(reps):
        for k, f in runs.items():
            a, b = time.perf_counter(), time.process_time()
            f()
            wall[k].append(time.perf_counter() - a)
            cpu[k].append(time.process_time() - b)
    return {k: {"wall_min": min(wall[k]) * 1e3, "wall_median": float(np.median(wall[k])) * 1e3,
                "cpu_min": min(cpu[k]) * 1e3} for k in runs}


def main(argv: list[str] | None = None) -> int:
    from rapnet.io import open_dataset

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="dataset folder (e.g. .../middlebury2005_third)")
    parser.add_argument("--scene", default="Art")
    parser.add_argument("--reps", type=int, default=9)
    args = parser.parse_args(argv)
    sample = next((s for s in open_dataset(args.data) if s.name == args.scene), None)
    if sample is None:
        parser.error(f"no scene {args.scene!r} in {args.data}")
    h, w = sample.left.shape[:2]
    print(f"{args.scene} {w}x{h}, {sample.ndisp} disparities; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores (shared machine: times are noisy)")
    print("stages (CPU ms, min of reps):")
    for k, v in stage_times(sample.left, sample.right, sample.ndisp, args.reps).items():
        print(f"  {k:56s} {v:6.1f}")
    runs = whole_runs(sample.left, sample.right, sample.ndisp, args.reps)
    base = runs["opencv-sgbm"]["wall_median"]
    print("whole runs, interleaved (ms):")
    for k, r in runs.items():
        print(f"  {k:14s} wall min {r['wall_min']:6.1f} median {r['wall_median']:6.1f} (x{r['wall_median'] / base:.2f})"
              f"  CPU min {r['cpu_min']:6.1f}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
