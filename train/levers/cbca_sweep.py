"""Cross-based cost aggregation (CBCA) of the learned cost before its SGM: the lever MC-CNN used
with its accurate network.

Each pixel's support is a cross-based region (Zhang, Lu & Lafruit 2009): arms run left, right,
up and down from the pixel while the grey level stays within ``tau`` of its own, at most ``L``
pixels; the region is the union of the horizontal arms of the pixels on its vertical arm (an
aggregation horizontal then vertical; MC-CNN alternates the order per iteration, as here). The
cost of each disparity is replaced by its mean over the region, ``iters`` times. The arms are
the left image's alone (MC-CNN intersects them with the right image's at each disparity).

Each pair's learned cost volume (the preset's own: luo9s-onnx-sgm's -log softmax x 0.5 with a
3x3 mean) is computed once; each setting aggregates it and runs the preset's SGM and refinement
through the call ``StereoMatcher.compute`` makes (``sgm_sweep.after_cost``). One JSON line per
setting is appended to ``--out``: bad-2 % (all pixels with ground truth) per folder, mean over
its scenes, and per scene. Settings: ``none`` (the preset itself, a check of the chain) and
``TAU:L:ITERS`` (grey levels of 255, pixels, count).

The run of the model card (development set and the val-bin renders only):

    D=../shared/data/stereo
    python train/levers/cbca_sweep.py --out out/cbca_sweep.jsonl \\
        --data $D/middlebury2001 --data $D/middlebury2003_quarter --data $D/middlebury2005_third \\
        --data data/render/val_bin --setting none,8:5:1,8:9:2,16:9:2,8:14:2,4:9:2,8:9:4
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sgm_sweep import after_cost, done_settings  # noqa: E402

from rapnet.io import iter_scenes  # noqa: E402
from rapnet.metrics import evaluate  # noqa: E402
from rapnet.stereo import StereoMatcher, load_config  # noqa: E402
from rapnet.types import CostVolume  # noqa: E402


def arms(grey: np.ndarray, tau: float, length: int) -> dict[str, np.ndarray]:
    """int32 (H, W) arm lengths of every pixel, keyed 'left', 'right', 'up', 'down': how many
    consecutive pixels in that direction lie within ``tau`` grey levels of the pixel, at most
    ``length``, stopping at the border."""
    H, W = grey.shape
    out = {}
    for name, (dy, dx) in {"left": (0, -1), "right": (0, 1), "up": (-1, 0), "down": (1, 0)}.items():
        arm = np.zeros((H, W), np.int32)
        alive = np.ones((H, W), bool)
        for k in range(1, length + 1):
            ys, xs = np.arange(H)[:, None] + dy * k, np.arange(W)[None, :] + dx * k
            inside = (ys >= 0) & (ys < H) & (xs >= 0) & (xs < W)
            yc, xc = np.clip(ys, 0, H - 1), np.clip(xs, 0, W - 1)
            near = np.abs(grey[yc, xc] - grey) < tau
            alive &= inside & near
            if not alive.any():
                break
            arm += alive
        out[name] = arm
    return out


def _arm_sum(v: np.ndarray, lo: np.ndarray, hi: np.ndarray, axis: int) -> np.ndarray:
    """Sum of ``v`` (H, W, D) along ``axis`` over [i - lo, i + hi] for every index i."""
    n = v.shape[axis]
    pad = [(0, 0)] * 3
    pad[axis] = (1, 0)
    cs = np.pad(np.cumsum(v, axis=axis, dtype=np.float64), pad)
    idx = np.arange(n).reshape((-1, 1) if axis == 0 else (1, -1))
    top = np.take_along_axis(cs, (idx + hi + 1)[..., None], axis=axis)
    bot = np.take_along_axis(cs, (idx - lo)[..., None], axis=axis)
    return (top - bot).astype(np.float32)


def cbca(cost: np.ndarray, grey: np.ndarray, tau: float, length: int, iters: int) -> np.ndarray:
    """``cost`` (H, W, D; +inf where a disparity leaves the right view) averaged ``iters`` times
    over each pixel's cross-based support region (module docstring); +inf stays where no finite
    cost lies in the region."""
    a = arms(grey.astype(np.float32), tau, length)
    finite = np.isfinite(cost)
    val = np.where(finite, cost, 0.0).astype(np.float32)
    for i in range(iters):
        order = (("left", "right", 1), ("up", "down", 0)) if i % 2 == 0 else (("up", "down", 0), ("left", "right", 1))
        s, n = val * finite, finite.astype(np.float32)
        for lo, hi, axis in order:
            s, n = _arm_sum(s, a[lo], a[hi], axis), _arm_sum(n, a[lo], a[hi], axis)
        val = np.where(n > 0, s / np.maximum(n, 1e-6), 0.0).astype(np.float32)
    return np.where(finite, val, np.inf).astype(np.float32)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="luo9s-onnx-sgm", help="preset name or YAML file")
    p.add_argument("--data", action="append", required=True, help="a benchmark folder (repeat)")
    p.add_argument("--setting", required=True, help="comma-separated: none, TAU:L:ITERS")
    p.add_argument("--out", required=True, help="JSON lines, appended (settings already there are skipped)")
    a = p.parse_args(argv)

    out = Path(a.out)
    done = done_settings(out)
    matcher = StereoMatcher.from_preset(a.preset)
    cfg = load_config(a.preset)
    pairs = []
    for folder in a.data:
        for s in tqdm(list(iter_scenes(folder)), desc=f"cost {Path(folder).name}", unit="pair"):
            grey, _ = matcher.prepare(s.left, s.right)
            raw = s.left if s.left.ndim == 2 else cv2.cvtColor(s.left, cv2.COLOR_BGR2GRAY)
            cv = matcher.cost_volume(s.left, s.right, 0, int(s.ndisp))
            pairs.append((Path(folder).name, cv.cost, grey, raw.astype(np.float32), s.gt, s.nonocc))
    out.parent.mkdir(parents=True, exist_ok=True)
    for spec in tqdm([v for v in a.setting.split(",") if v], desc="settings", unit="setting"):
        if spec in done:
            continue
        t0 = time.perf_counter()
        per: dict[str, list[float]] = {}
        params = None if spec == "none" else spec.split(":")
        for name, cost, grey, raw, gt, nonocc in pairs:
            if params is not None:
                tau, length, iters = params
                cost = cbca(cost, raw, float(tau), int(length), int(iters))
            d = after_cost(cfg, CostVolume(cost, 0), grey)
            per.setdefault(name, []).append(round(float(evaluate(d, gt, nonocc)["bad_2"]), 2))
        rec = {"setting": spec, "preset": a.preset, "bad_2": {k: round(float(np.mean(v)), 2) for k, v in per.items()},
               "per_scene": per, "seconds": round(time.perf_counter() - t0, 1)}
        with open(out, "a") as fh:
            fh.write(json.dumps(rec) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
