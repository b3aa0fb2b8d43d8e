"""Training of the colour model (:mod:`rapnet.perception.colour_model`) on our renders.

The network, its training and its export are the size model's (:mod:`rapnet.train.sizenet`),
with the colour head (:func:`colour_head`): the colour model's inputs, one output per plastic,
and no brightness changes in training (its input keeps the light's level, which tells white
from light grey). Samples are the located targets of a known colour that the pipeline itself
makes on rendered bin scenes (:func:`scene_samples`), each labelled with the plastic of the
brick whose instance covers at least half its mask; targets on no brick are left out (the
Gaussians, not the model, keep those of no plastic out). They are written per seed by
:func:`rapnet.train.sizenet.write_seed_samples` with ``head=colour_head(names)``.
"""

from __future__ import annotations

import numpy as np

from rapnet.perception.colour_model import N_CHANNELS, N_SCALARS, target_colour_inputs
from rapnet.perception.size_model import CROP_PX
from rapnet.train.sizenet import Head, brick_under

__all__ = ["colour_head", "scene_samples"]


def _colour_accuracy(p: np.ndarray, data: dict) -> dict:
    y, rule = data["label"], data["rule"]
    if not len(y):
        return {"colour_accuracy": float("nan"), "classifier_accuracy": float("nan")}
    return {"colour_accuracy": float(np.mean(p.argmax(1) == y)), "classifier_accuracy": float(np.mean(rule == y))}


def colour_head(names) -> Head:
    """The colour model's :class:`~rapnet.train.sizenet.Head` for the plastics ``names`` (the
    perception config's colours, in its order)."""
    return Head("colournet", tuple(names), N_CHANNELS, N_SCALARS, False, _colour_accuracy, scene_samples)


def scene_samples(locator, scene) -> dict:
    """The located targets of a known colour on one rendered scene that lie at least half on one
    brick: ``image`` (N, C, S, S) float16, ``scalars`` (N, K) float32, ``label`` (N,) int64 (the
    brick's plastic, an index into the config's colours), ``rule`` (N,) the classifier's colour
    index (-1 for one not among them)."""
    from rapnet.perception.geometry import Rig
    from rapnet.perception.pipeline import colour_inputs
    from rapnet.perception.truth import brick_truths

    names = locator.config.colour_names
    disp, _ = locator.detection_disparity(scene.left, scene.right)
    res = locator.locate(scene.left, scene.right, disp)
    inputs = colour_inputs(res.targets, scene.left, locator.config)
    empty = {"image": np.zeros((0, N_CHANNELS, CROP_PX, CROP_PX), np.float16),
             "scalars": np.zeros((0, N_SCALARS), np.float32), "label": np.zeros(0, np.int64),
             "rule": np.zeros(0, np.int64)}
    if inputs is None:
        return empty
    index, images, scalars = target_colour_inputs(inputs, scene.left, Rig.from_calibration(locator.calib))
    truths = {b.id: b for b in brick_truths(scene)}
    keep, labels, rule = [], [], []
    for j, i in enumerate(index):
        t = inputs.targets[i]
        b = brick_under(truths, scene.masks, t.detection.mask)
        if b is None or b.colour not in names:
            continue
        keep.append(j)
        labels.append(names.index(b.colour))
        rule.append(names.index(t.detection.colour) if t.detection.colour in names else -1)
    if not keep:
        return empty
    return {"image": images[keep].astype(np.float16), "scalars": scalars[keep],
            "label": np.asarray(labels, np.int64), "rule": np.asarray(rule, np.int64)}
