"""Sweep a stereo preset's SGM penalties on benchmark folders: the learned cost once, SGM many times.

Each pair's cost volume is computed once with the preset's own cost; every setting then runs
only the preset's optimiser and refinement on it, the very chain ``StereoMatcher.compute`` runs
after its cost (so a setting's figures are those ``rapnet bench`` gives its preset file). One
JSON line per setting is appended to ``--out``: bad-2 % (all pixels with ground truth, missing
estimates bad) per folder, mean over its scenes. Settings already in ``--out`` are skipped, so
an interrupted sweep resumes. Volumes stay in memory (about 1.5 GB for the development set and
the six val-bin renders at 64-128 disparities).

The sweep that chose luo9s-onnx-sgm's penalties (rapnet/weights/MODEL_CARD.md):

    D=../shared/data/stereo
    python train/levers/sgm_sweep.py --preset luo9s-onnx-sgm --out out/sgm_sweep.jsonl \\
        --data $D/middlebury2001 --data $D/middlebury2003_quarter --data $D/middlebury2005_third \\
        --data data/render/val_bin --p1 2,4,8,12 --p2 16,32,48,64,96 --p2-gamma 0,10,20,40
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from rapnet.fused import sgm_winners_applies
from rapnet.io import iter_scenes
from rapnet.metrics import evaluate
from rapnet.stereo import StereoMatcher, load_config


def after_cost(cfg, cv, left_grey: np.ndarray) -> np.ndarray:
    """The disparity ``StereoMatcher.compute`` makes of cost volume ``cv`` (d_min 0) under ``cfg``:
    a whole frame is the region at column 0 where the fused SGM + winners pass applies."""
    x0 = 0 if sgm_winners_applies(cfg, True) else None
    return StereoMatcher(cfg).optimise(cv, left_grey, x0=x0).data


def done_settings(out: Path) -> set:
    """The settings a sweep's JSON lines file ``out`` holds already (none if it is not there)."""
    return {json.loads(line)["setting"] for line in out.read_text().splitlines() if line.strip()} \
        if out.exists() else set()


def floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="luo9s-onnx-sgm", help="preset name or YAML file")
    p.add_argument("--data", action="append", required=True, help="a benchmark folder (repeat)")
    p.add_argument("--p1", type=floats, default=[8.0])
    p.add_argument("--p2", type=floats, default=[32.0])
    p.add_argument("--p2-gamma", type=floats, default=[20.0], help="0: a constant P2")
    p.add_argument("--paths", type=lambda t: [int(v) for v in t.split(",")], default=[4])
    p.add_argument("--out", required=True, help="JSON lines, appended (a sweep resumes)")
    a = p.parse_args(argv)

    out = Path(a.out)
    done = done_settings(out)
    matcher = StereoMatcher.from_preset(a.preset)
    pairs = []
    for folder in a.data:
        for s in tqdm(list(iter_scenes(folder)), desc=f"cost {Path(folder).name}", unit="pair"):
            grey, _ = matcher.prepare(s.left, s.right)
            cv = matcher.cost_volume(s.left, s.right, 0, int(s.ndisp))
            pairs.append((Path(folder).name, cv, grey, s.gt, s.nonocc))
    out.parent.mkdir(parents=True, exist_ok=True)
    grid = list(itertools.product(a.p1, a.p2, a.p2_gamma, a.paths))
    for p1, p2, gamma, paths in tqdm(grid, desc="settings", unit="setting"):
        setting = {"p1": p1, "p2": p2, "p2_gamma": gamma, "paths": paths}
        key = json.dumps(setting, sort_keys=True)
        if key in done:
            continue
        cfg = load_config(a.preset, optimise=dict(name="sgm", **setting))
        t0 = time.perf_counter()
        per: dict[str, list[float]] = {}
        for name, cv, grey, gt, nonocc in pairs:
            d = after_cost(cfg, cv, grey)
            per.setdefault(name, []).append(float(evaluate(d, gt, nonocc)["bad_2"]))
        rec = {"preset": a.preset, "setting": key, "params": setting,
               "bad_2": {k: float(np.mean(v)) for k, v in per.items()}, "per_scene": per,
               "seconds": round(time.perf_counter() - t0, 2)}
        with open(out, "a") as fh:   # one whole line per setting: a killed sweep loses at most one
            fh.write(json.dumps(rec) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
