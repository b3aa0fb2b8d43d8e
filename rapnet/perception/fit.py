"""Fitting the colour models to labelled images (rendered bin samples are labelled).

For each brick whose top face is at least half visible, the pixels of its top face
(the projected face polygon, eroded by one pixel, where ``masks.png`` shows the brick)
are converted to Lab; each colour's Gaussian is fitted to the pixels of all its bricks,
at most ``per_brick`` pixels from each so large bricks do not dominate.

The colour classifier (:func:`fit_classifier`) learns from one colour per face instead: its
median under the frame's camera gains (:func:`~rapnet.perception.colour.palette_gains` over the
frame's faces against the config's models), as the pipeline names a located brick.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np

from rapnet.errors import DatasetError
from rapnet.perception.colour import balanced_lab, fit_colour_classifier, fit_colour_model, palette_gains, to_lab
from rapnet.perception.config import PerceptionConfig
from rapnet.perception.truth import brick_truths, load_rendered_scene

__all__ = ["scene_dirs", "collect_colour_pixels", "collect_face_colours", "fit_config", "fit_classifier"]


def scene_dirs(folders) -> list[Path]:
    """Sample folders (those holding objects.json) in the given folders or the folders themselves."""
    out = []
    for f in folders:
        p = Path(f)
        if (p / "objects.json").is_file():
            out.append(p)
        elif p.is_dir():
            out += sorted(c for c in p.iterdir() if (c / "objects.json").is_file())
        else:
            raise DatasetError(f"labelled data folder not found: {p}")
    if not out:
        raise DatasetError(f"no labelled samples (folders with objects.json and masks.png) in {list(map(str, folders))}")
    return out


def _faces(sc):
    """(brick, bool mask of its top face) for the bricks of a scene whose top is at least half visible."""
    for b in brick_truths(sc):
        if b.visible_fraction < 0.5:
            continue
        face = np.zeros(sc.masks.shape, np.uint8)
        cv2.fillPoly(face, [np.round(b.polygon_px * 16).astype(np.int32)], 1, shift=4)
        yield b, cv2.erode(face, np.ones((3, 3), np.uint8)).astype(bool) & (sc.masks == b.id)


def collect_colour_pixels(dirs, per_brick: int = 200, seed: int = 0) -> dict[str, np.ndarray]:
    """colour name -> (N, 3) Lab pixels of bricks' top faces."""
    rng = np.random.default_rng(seed)
    acc: dict[str, list] = {}
    for d in dirs:
        sc = load_rendered_scene(d)
        lab = to_lab(sc.left)
        for b, face in _faces(sc):
            px = lab[face]
            if len(px) > per_brick:
                px = px[rng.choice(len(px), per_brick, replace=False)]
            acc.setdefault(b.colour, []).append(px)
    return {k: np.concatenate(v) for k, v in acc.items() if sum(len(p) for p in v) >= 10}


def fit_config(dirs, base: PerceptionConfig, per_brick: int = 200) -> PerceptionConfig:
    """``base`` with its colour models fitted to the labelled samples in ``dirs``."""
    pixels = collect_colour_pixels(dirs, per_brick)
    models = tuple(fit_colour_model(name, px) for name, px in sorted(pixels.items()))
    notes = {"fitted_on": [str(d) for d in dirs][:50], "samples": len(dirs),
             "pixels": {k: int(len(v)) for k, v in sorted(pixels.items())}}
    # a classifier learnt under the old models' gains is stale: refit it (--classifier)
    return dataclasses.replace(base, colours=models, notes=notes, colour_classifier=None)


def collect_face_colours(dirs, base: PerceptionConfig) -> tuple[np.ndarray, list[str]]:
    """(N, 3) Lab of each labelled top face's median colour under its frame's gains, and its colour name."""
    models = list(base.colours)
    labs, names = [], []
    for d in dirs:
        sc = load_rendered_scene(d)
        faces = [(b.colour, np.median(sc.left[f].astype(np.float64), axis=0)) for b, f in _faces(sc) if f.sum() >= 10]
        if not faces:
            continue
        med = np.array([m for _, m in faces])
        gains = np.ones(3) if base.balance_prior is None else palette_gains(med, models, float(base.balance_prior))
        labs.append(balanced_lab(med, gains))
        names += [c for c, _ in faces]
    return (np.concatenate(labs) if labs else np.zeros((0, 3), np.float32)), names


def fit_classifier(dirs, base: PerceptionConfig, epochs: int = 800) -> PerceptionConfig:
    """``base`` with a colour classifier fitted to the labelled faces in ``dirs`` (its colour models kept).

    Raises:
        DatasetError: no face of at least 10 pixels, or faces of colours ``base`` has no model of.
    """
    lab, names = collect_face_colours(dirs, base)
    if len(names) < 10:
        raise DatasetError(f"{len(names)} labelled top faces in {len(dirs)} samples are too few to fit a colour "
                           "classifier (need >= 10)")
    unknown = sorted(set(names) - set(base.colour_names))
    if unknown:
        raise DatasetError(f"the labelled bricks have colours {unknown} that the config has no model of; "
                           "fit the models first (`rapnet perception fit` without --classifier)")
    clf = fit_colour_classifier(lab, names, epochs=epochs, names=tuple(base.colour_names))
    pred = [clf.names[i] for i in clf.probabilities(lab).argmax(axis=1)]
    notes = {**base.notes, "classifier_fitted_on": [str(d) for d in dirs][:50], "classifier_samples": len(dirs),
             "classifier_faces": len(names),
             "classifier_train_accuracy": round(float(np.mean([a == b for a, b in zip(pred, names)])), 4)}
    return dataclasses.replace(base, colour_classifier=clf, notes=notes)
