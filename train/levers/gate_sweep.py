"""Census and the learned cost, mixed per pixel by a gate: t * census + (1 - t) * learned.

The lever behind the model card's "gated census + learned" table. Where census is sure (texture)
it should decide, where it reads noise (a plain surface) the learned cost, which our renders
taught plain surfaces. Each pair's two volumes are computed once (census-sgm's 7x7 census bits;
luo9s-onnx-sgm's learned cost, -log softmax x 0.5 with a 3x3 mean); every gate then runs
census-sgm's SGM and refinement on the mixed volume through the call ``StereoMatcher.compute``
makes (``sgm_sweep.after_cost``). One JSON line per gate is appended to ``--out``: bad-2 % (all
pixels with ground truth) per folder, mean over its scenes, and per scene.

Gates (``t`` in [0, 1], 1 = census alone):
    census                  t = 1 (census-sgm itself; a check of the chain)
    learned                 t = 0
    std:S[:W]               local grey std in a WxW window (default 7, the census window) over S, clipped
    blurstd:S               the same on the grey image after a 3x3 Gaussian (read noise down)
    cmin:LO:HI              census's best cost (5x5 mean): LO bits or fewer -> 1, HI or more -> 0
    lconf:LO:HI             the learned cost's peak probability: LO or less -> census, HI or more -> learned

The run of the card (development set and the val-bin renders only):

    D=../shared/data/stereo
    python train/levers/gate_sweep.py --out out/gate_sweep.jsonl --paths 8 \\
        --data $D/middlebury2001 --data $D/middlebury2003_quarter --data $D/middlebury2005_third \\
        --data data/render/val_bin --gate census,learned,std:2,std:3,std:6,std:10,std:3:11,blurstd:6,cmin:6:16,lconf:0.2:0.5
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sgm_sweep import after_cost  # noqa: E402

from rapnet.io import iter_scenes  # noqa: E402
from rapnet.metrics import evaluate  # noqa: E402
from rapnet.stereo import StereoMatcher, load_config  # noqa: E402
from rapnet.types import CostVolume  # noqa: E402


def local_std(grey: np.ndarray, win: int) -> np.ndarray:
    m = cv2.blur(grey, (win, win))
    return np.sqrt(np.maximum(cv2.blur(grey * grey, (win, win)) - m * m, 0.0))


def gate(spec: str, census: np.ndarray, learned: np.ndarray, grey: np.ndarray) -> np.ndarray:
    """(H, W) weight of census for gate ``spec`` (see the module docstring)."""
    name, *args = spec.split(":")
    a = [float(v) for v in args]
    if name == "census":
        return np.ones(grey.shape, np.float32)
    if name == "learned":
        return np.zeros(grey.shape, np.float32)
    if name in ("std", "blurstd"):
        src = cv2.GaussianBlur(grey, (3, 3), 0) if name == "blurstd" else grey
        return np.clip(local_std(src, int(a[1]) if len(a) > 1 else 7) / a[0], 0, 1)
    if name == "cmin":
        best = np.where(np.isfinite(census), census, np.inf).min(-1)
        best = cv2.blur(np.where(np.isfinite(best), best, 0).astype(np.float32), (5, 5))
        return np.clip((a[1] - best) / (a[1] - a[0]), 0, 1)
    if name == "lconf":
        best = np.where(np.isfinite(learned), learned, np.inf).min(-1)
        peak = np.exp(-2.0 * np.where(np.isfinite(best), best, 50.0))  # the cost is 0.5 x -log p
        return 1 - np.clip((peak - a[0]) / (a[1] - a[0]), 0, 1)
    raise SystemExit(f"unknown gate {spec!r}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", action="append", required=True, help="a benchmark folder (repeat)")
    p.add_argument("--gate", required=True, help="comma-separated gates (module docstring)")
    p.add_argument("--paths", type=int, default=8, help="SGM paths (census-sgm: 8)")
    p.add_argument("--out", required=True, help="JSON lines, appended")
    a = p.parse_args(argv)

    cen, lrn = StereoMatcher.from_preset("census-sgm"), StereoMatcher.from_preset("luo9s-onnx-sgm")
    cfg = load_config("census-sgm", optimise={"paths": a.paths})
    pairs = []
    for folder in a.data:
        for s in tqdm(list(iter_scenes(folder)), desc=f"cost {Path(folder).name}", unit="pair"):
            grey, _ = lrn.prepare(s.left, s.right)
            cc = cen.cost_volume(s.left, s.right, 0, int(s.ndisp)).cost
            lc = lrn.cost_volume(s.left, s.right, 0, int(s.ndisp)).cost
            pairs.append((Path(folder).name, cc, lc, grey, s.gt, s.nonocc))
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for spec in tqdm(a.gate.split(","), desc="gates", unit="gate"):
        per: dict[str, list[float]] = {}
        for name, cc, lc, grey, gt, nonocc in pairs:
            t = gate(spec, cc, lc, grey)[..., None].astype(np.float32)
            with np.errstate(invalid="ignore"):  # inf * 0 where a disparity leaves the right view
                mixed = t * cc + (1 - t) * lc
            mixed = np.where(np.isfinite(cc) & np.isfinite(lc), mixed, np.inf).astype(np.float32)
            d = after_cost(cfg, CostVolume(mixed, 0), grey)
            per.setdefault(name, []).append(round(float(evaluate(d, gt, nonocc)["bad_2"]), 2))
        rec = {"gate": spec, "paths": a.paths, "bad_2": {k: round(float(np.mean(v)), 2) for k, v in per.items()},
               "per_scene": per}
        with open(out, "a") as fh:
            fh.write(json.dumps(rec) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
