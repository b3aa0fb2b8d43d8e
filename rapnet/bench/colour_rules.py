"""How each rule for a brick's plastic names the located bricks of rendered bin scenes.

    python -m rapnet.bench.colour_rules [--seed 5661] [--seeds 70] [--count 12]
        [--method luo-onnx-roi] [--weights 0.3,0.4,0.5,0.6,0.7,0.8] [--json OUT]

The perception pipeline of ``--method`` locates each of ``--count`` cached ``bin_robot``
renders of seeds ``--seed`` .. ``--seed + --seeds - 1`` (rendered where missing, as the
localisation suite does), under the shipped config. For every located target whose colour the
classifier names, both opinions on its plastic are read once: the colour classifier's
probabilities and the colour model's. Each rule is then replayed on the same opinions:

- ``switch``: the model's plastic where its probability is at least ``colour_model_confidence``,
  else the classifier's (the pipeline's rule without ``colour_model_weight``);
- ``pooled w``: the plastic of the model's probabilities to the power w times the classifier's
  to the power 1 - w (:func:`~rapnet.perception.pipeline.pooled_colour`).

Both are the pipeline's own rule (:func:`~rapnet.perception.pipeline.colour_rule`).

Bricks are scored as the localisation suite scores colour: the target that claims each brick
whose top face is at least half visible, where it is located. Per rule: the fraction named
right and, against ``switch``, how many it sets right and wrong. ``configured`` is what the
pipeline itself named (the replay of the config's own rule gives the same). Choose seeds that
no opinion was fitted on (``rapnet/weights/MODEL_CARD.md`` says which those were): a rule chosen
on the seeds the model learned flatters it.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Optional, Sequence

import numpy as np

from rapnet.errors import ConfigError

__all__ = ["frame_opinions", "replay", "colour_rules", "main"]

DEFAULT_WEIGHTS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8)


def frame_opinions(targets: list, image: np.ndarray, config, rig) -> dict:
    """{id(target): (model probabilities, classifier probabilities)} of the located targets whose
    colour the classifier names, in the colour model's order of plastics, as
    :func:`~rapnet.perception.pipeline.recoloured` read them (its inputs do not depend on the
    colours it gave). Empty where the frame has too few sure bricks to balance, or the config
    has no colour model or classifier."""
    from rapnet.perception.pipeline import classifier_names, colour_inputs, colour_opinions

    if config.colour_model is None or config.colour_classifier is None:
        return {}
    inputs = colour_inputs(targets, image, config)
    if inputs is None:
        return {}
    named = [n is not None for n in classifier_names(inputs, config)]
    index, probs, q = colour_opinions(inputs, named, image, config, rig)
    return {id(inputs.targets[i]): (p, qq) for i, p, qq in zip(index, probs, q)}


def rule_names(weights: Sequence[float]) -> list[str]:
    return ["switch"] + [f"pooled {w:g}" for w in weights]


def replay(records: Sequence[dict], classes: Sequence[str], confidence: float,
           weights: Sequence[float]) -> dict:
    """Each rule's colours for ``records`` ({"truth", "final", "p", "q"}; p and q None where the
    model did not read the target, which keeps its ``final`` colour), scored: per rule the
    fraction right and, against ``switch``, the bricks it sets right (``gained``) and wrong
    (``lost``)."""
    from rapnet.perception.pipeline import colour_rule

    names = rule_names(weights)
    picks = {n: [] for n in names}
    for r in records:
        if r["p"] is None:
            for n in names:
                picks[n].append(r["final"])
            continue
        p, q = np.asarray(r["p"]), np.asarray(r["q"])
        switch = colour_rule(p, q, None, confidence)
        picks["switch"].append(classes[switch[0] if switch is not None else int(np.argmax(q))])
        for w, n in zip(weights, names[1:]):
            picks[n].append(classes[colour_rule(p, q, w, confidence)[0]])
    truth = [r["truth"] for r in records]
    base = [a == b for a, b in zip(picks["switch"], truth)]
    out = {"bricks": len(records),
           "configured": round(float(np.mean([r["final"] == r["truth"] for r in records])), 4) if records else None}
    for n in names:
        right = [a == b for a, b in zip(picks[n], truth)]
        out[n] = {"colour_accuracy": round(float(np.mean(right)), 4) if records else None,
                  "gained": int(sum(r and not b for r, b in zip(right, base))),
                  "lost": int(sum(b and not r for r, b in zip(right, base)))}
    return out


def _scene_records(locator, scene, config) -> list[dict]:
    from rapnet.bench.localisation import brick_claims
    from rapnet.perception.geometry import Rig

    res = locator.locate(scene.left, scene.right)
    ops = frame_opinions(res.targets, scene.left, config, Rig.from_calibration(locator.calib))
    truths, claims, _ = brick_claims(scene, res.targets)
    rows = []
    for k, t in claims.items():
        if truths[k].visible_fraction < 0.5 or not t.ok:
            continue
        p, q = ops.get(id(t), (None, None))
        rows.append({"truth": truths[k].colour, "final": t.detection.colour,
                     "p": None if p is None else p.tolist(), "q": None if q is None else q.tolist()})
    return rows


def colour_rules(method: str = "luo-onnx-roi", seed: int = 5661, seeds: int = 70, count: int = 12,
                 weights: Sequence[float] = DEFAULT_WEIGHTS, progress: bool = True) -> dict:
    """The rules on the renders of ``seeds`` seeds from ``seed`` (see the module docstring); JSON-ready."""
    from tqdm import tqdm

    from rapnet.bench.localisation import cache_dir, render_cache
    from rapnet.io import load_calibration
    from rapnet.perception.config import load_perception_config
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.perception.truth import load_rendered_scene

    cfg = load_perception_config()
    if cfg.colour_model is None or cfg.colour_classifier is None:
        raise ConfigError("colour_rules: the perception config has no colour model or no colour classifier, "
                          "so there are no two opinions to compare; use a config with both (the shipped bricks.yaml)")
    records, per_seed = [], {}
    for s in tqdm(range(seed, seed + seeds), desc="colour rules", unit="seed", disable=not progress):
        cache = cache_dir(s)
        dirs = render_cache(cache, count, s)
        locator = BrickLocator(cfg, load_calibration(cache / "rig.yaml"), method)
        rows = [r for d in dirs for r in _scene_records(locator, load_rendered_scene(d), cfg)]
        per_seed[s] = replay(rows, cfg.colour_model.classes, cfg.colour_model_confidence, weights)
        records += rows
    return {"method": method, "seeds": [seed, seed + seeds - 1], "count": count,
            "colour_model_confidence": cfg.colour_model_confidence,
            "colour_model_weight": cfg.colour_model_weight, "weights": list(weights),
            "summary": replay(records, cfg.colour_model.classes, cfg.colour_model_confidence, weights),
            "per_seed": per_seed}


def table(result: dict) -> str:
    s = result["summary"]
    lines = [f"{s['bricks']} bricks, {result['method']}, seeds {result['seeds'][0]}-{result['seeds'][1]}; "
             f"the pipeline as configured: {s['configured']}",
             "| rule | colour right | set right (vs switch) | set wrong |", "|---|---:|---:|---:|"]
    for n in rule_names(result["weights"]):
        lines.append(f"| {n} | {s[n]['colour_accuracy']} | {s[n]['gained']} | {s[n]['lost']} |")
    return "\n".join(lines)


def main(argv: Optional[list[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rapnet.bench.colour_rules", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--method", default="luo-onnx-roi")
    ap.add_argument("--seed", type=int, default=5661)
    ap.add_argument("--seeds", type=int, default=70)
    ap.add_argument("--count", type=int, default=12)
    ap.add_argument("--weights", default=",".join(f"{w:g}" for w in DEFAULT_WEIGHTS))
    ap.add_argument("--json", default=None)
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    try:
        weights = [float(w) for w in a.weights.split(",") if w.strip()]
    except ValueError:
        ap.error(f"--weights: expected numbers in (0, 1) separated by commas, got {a.weights!r}")
    if not weights or not all(0 < w < 1 for w in weights):
        ap.error(f"--weights: expected numbers in (0, 1) separated by commas, got {a.weights!r}")
    if a.seeds < 1 or a.count < 1:
        ap.error("--seeds and --count: expected at least 1")
    res = colour_rules(a.method, a.seed, a.seeds, a.count, weights, progress=not a.quiet)
    print(table(res))
    if a.json:
        from rapnet.io.atomic import atomic_write_text

        atomic_write_text(a.json, json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
