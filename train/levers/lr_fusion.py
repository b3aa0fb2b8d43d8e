"""Census-sgm and luo9s-onnx-sgm fused per pixel after their LR checks (disparity, not cost).

The lever behind the model card's "fused after the LR check" table. The cost-level gate
(``gate_sweep.py``) mixes the two costs before SGM; this one runs each preset to its LR check (its
subpixel step and ``lr_check`` only), so that each map says where it holds, picks one disparity per
pixel by a rule, and finishes the picked map with census-sgm's remaining steps (median, border fill,
background fill). The question it answers: does census's own left-right check mark the pixels
where census fails on our renders, so that the learned map could take them?

Rules:
    census, learned       the presets themselves (their full chains; a check of the setup)
    census_then_learned   census where its LR check holds, else the learned disparity
    learned_then_census   the learned disparity where its LR check holds, else census
    std:S                 census_then_learned where the local grey std (7x7, grey levels) is at
                          least S, learned_then_census below it
    agree:K               census where it holds and lies within K px of the learned full map,
                          else learned_then_census

Beside the bad-2 of each rule, it prints per folder how the LR check splits the errors: the
share of ground-truth pixels census keeps, census's bad-2 within them, and the learned map's bad-2
within and outside them. The run of the card (development set and the rendered validation only):

    D=../shared/data/stereo
    python train/levers/lr_fusion.py --out out/lr_fusion.json --data $D/middlebury2001 \\
        --data $D/middlebury2003_quarter --data $D/middlebury2005_third --data data/render/val_bin \\
        --data data/render/val_flying --data data/render/val_rooms
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gate_sweep import local_std  # noqa: E402

from rapnet.chain import refine_step  # noqa: E402
from rapnet.io import iter_scenes  # noqa: E402
from rapnet.metrics import evaluate  # noqa: E402
from rapnet.stereo import StereoMatcher, load_config  # noqa: E402

RULES = "census,learned,census_then_learned,learned_then_census,std:2,std:4,std:8,agree:1,agree:2"
#: The steps each preset runs before the rule: the two that decide where a map holds.
TO_LR = [{"name": "subpixel", "method": "parabola"}, {"name": "lr_check", "max_diff": 1}]


def fused(rule: str, p: dict, finish) -> np.ndarray:
    """The disparity map of ``rule`` (module docstring) for one pair's maps ``p``; ``finish(d,
    ndisp)`` runs census-sgm's steps after its LR check on a picked map."""
    c, lr = p["census_lr"], p["learned_lr"]
    c_ok, l_ok = np.isfinite(c), np.isfinite(lr)
    name, _, arg = rule.partition(":")
    if name == "census":
        return p["census"]
    if name == "learned":
        return p["learned"]
    c_first, l_first = np.where(c_ok, c, lr), np.where(l_ok, lr, c)
    if name == "census_then_learned":
        return finish(c_first, p["nd"])
    if name == "learned_then_census":
        return finish(l_first, p["nd"])
    if name == "std":
        return finish(np.where(local_std(p["grey"], 7) >= float(arg), c_first, l_first), p["nd"])
    if name == "agree":
        ok = c_ok & (np.abs(np.where(c_ok, c, 0) - np.nan_to_num(p["learned"], nan=-1e3)) <= float(arg))
        return finish(np.where(ok, c, l_first), p["nd"])
    raise SystemExit(f"unknown rule {rule!r}")


def lr_split(p: dict) -> tuple[float, float, float, float]:
    """(share of known pixels census's LR check keeps, census's bad-2 within them, the learned
    map's bad-2 within them, and outside them), as fractions."""
    gt = p["gt"]
    known = np.isfinite(gt)
    g = np.where(known, gt, 0.0)
    kept = known & np.isfinite(p["census_lr"])
    c_bad = kept & (np.abs(np.where(kept, p["census_lr"], 0.0) - g) > 2)
    l_bad = known & ~(np.abs(np.nan_to_num(p["learned"], nan=-1e3) - g) <= 2)
    rest = known & ~kept
    return (kept.sum() / max(known.sum(), 1), c_bad.sum() / max(kept.sum(), 1),
            (l_bad & kept).sum() / max(kept.sum(), 1), (l_bad & rest).sum() / max(rest.sum(), 1))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", action="append", required=True, help="a benchmark folder (repeat)")
    p.add_argument("--rule", default=RULES, help=f"comma-separated rules (default {RULES})")
    p.add_argument("--out", required=True, help="JSON: bad-2 per rule and folder, and the LR split")
    a = p.parse_args(argv)

    runs = {k: StereoMatcher(load_config(name, refine=TO_LR)) for k, name in
            (("census_lr", "census-sgm"), ("learned_lr", "luo9s-onnx-sgm"))}
    runs.update(census=StereoMatcher.from_preset("census-sgm"), learned=StereoMatcher.from_preset("luo9s-onnx-sgm"))
    rest = load_config("census-sgm").refine[2:]  # what census-sgm runs after its LR check

    def finish(d: np.ndarray, nd: int) -> np.ndarray:
        for step in rest:
            d = refine_step(step, d, None, None, None, nd)
        return d

    pairs = []
    for folder in a.data:
        for s in tqdm(list(iter_scenes(folder)), desc=Path(folder).name, unit="pair"):
            nd = int(s.ndisp)
            maps = {k: m.compute(s.left, s.right, 0, nd).data for k, m in runs.items()}
            grey = runs["census"].prepare(s.left, s.right)[0]
            pairs.append(dict(maps, folder=Path(folder).name, nd=nd, gt=s.gt, nonocc=s.nonocc,
                              grey=grey * 255.0 if grey.max() <= 1.0 + 1e-6 else grey))
    report: dict = {"bad_2": {}, "lr_split": {}}
    for rule in a.rule.split(","):
        per: dict[str, list[float]] = {}
        for q in pairs:
            per.setdefault(q["folder"], []).append(float(evaluate(fused(rule, q, finish), q["gt"], q["nonocc"])["bad_2"]))
        report["bad_2"][rule] = {k: round(float(np.mean(v)), 2) for k, v in per.items()}
        print(f"{rule:20s}", "  ".join(f"{k} {v:6.2f}" for k, v in report["bad_2"][rule].items()), flush=True)
    for folder in dict.fromkeys(q["folder"] for q in pairs):
        split = np.mean([lr_split(q) for q in pairs if q["folder"] == folder], axis=0)
        report["lr_split"][folder] = dict(zip(("census_kept", "census_bad_in_kept", "learned_bad_in_kept",
                                               "learned_bad_elsewhere"), (round(float(v), 3) for v in split)))
        print(folder, report["lr_split"][folder])
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
