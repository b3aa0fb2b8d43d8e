"""Validation during training: bad-2 of the learned cost with WTA and with SGM.

Run on the rendered validation split and on the real development sets (validation only;
they never feed the optimiser). bad-2 is the share of pixels with known ground truth
whose estimate is more than 2 px off or missing (all pixels, occluded included).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Optional

import numpy as np
import torch

from rapnet.nets.cost import LuoCost

__all__ = ["ValSample", "bad_n", "evaluate_samples", "load_val_sets"]


@dataclass
class ValSample:
    """A validation pair: images as read (uint8), float32 ground truth (NaN unknown)."""

    left: np.ndarray
    right: np.ndarray
    gt: np.ndarray
    ndisp: int
    group: str
    name: str


def bad_n(est: np.ndarray, gt: np.ndarray, n: float = 2.0) -> float:
    """Share of known-gt pixels with |est - gt| > n or est missing (NaN)."""
    known = np.isfinite(gt)
    if not known.any():
        return float("nan")
    err = np.abs(est[known] - gt[known])
    return float(np.mean(~(err <= n)))


def load_val_sets(dataset_dirs: Iterable[str], rendered: Iterable = ()) -> list[ValSample]:
    """Real development sets (rapnet.io layout) plus rendered validation scenes."""
    from rapnet.io.datasets import dataset_name, iter_scenes, read_scene

    out: list[ValSample] = []
    for d in dataset_dirs:
        for s in iter_scenes(d):
            if s.gt is not None:
                out.append(ValSample(s.left, s.right, s.gt, int(s.ndisp), s.dataset or dataset_name(d), s.name))
    for p in rendered:
        s = read_scene(p)
        if s.gt is not None:
            ndisp = int(s.ndisp)
            out.append(ValSample(s.left, s.right, s.gt, ndisp, f"render-{Path(p).parent.name}", s.name))
    return out


def _sgm_disparity(cv, p1: float, p2: float) -> Optional[np.ndarray]:
    try:
        from rapnet.optim.sgm import sgm
    except ImportError:
        return None
    agg = sgm(cv, p1=p1, p2=p2, paths=8)
    return (np.argmin(agg.cost, axis=2) + agg.d_min).astype(np.float32)


@torch.no_grad()
def evaluate_samples(net, samples: list[ValSample], output: str = "neg_log_softmax",
                     use_sgm: bool = True, p1: float = 1.0, p2: float = 8.0) -> dict[str, float]:
    """Mean bad-2 per group: keys ``<group>/wta_bad2`` and ``<group>/sgm_bad2``, and the
    mean over groups ``mean/wta_bad2``, ``mean/sgm_bad2``."""
    was_training = net.training
    scorer = LuoCost(net.eval(), output=output)
    per: dict[str, list[float]] = {}
    for s in samples:
        cv = scorer(s.left, s.right, 0, s.ndisp)
        wta = (np.argmin(cv.cost, axis=2)).astype(np.float32)
        per.setdefault(f"{s.group}/wta_bad2", []).append(bad_n(wta, s.gt))
        if use_sgm:
            d = _sgm_disparity(cv, p1, p2)
            if d is not None:
                per.setdefault(f"{s.group}/sgm_bad2", []).append(bad_n(d, s.gt))
    net.train(was_training)
    res = {k: float(np.mean(v)) for k, v in per.items()}
    for kind in ("wta_bad2", "sgm_bad2"):
        vals = [v for k, v in res.items() if k.endswith("/" + kind)]
        if vals:
            res[f"mean/{kind}"] = float(np.mean(vals))
    return res
