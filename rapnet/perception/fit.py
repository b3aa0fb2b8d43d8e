"""Fitting the colour models to labelled images (rendered bin samples are labelled).

For each brick whose top face is at least half visible, the pixels of its top face
(the projected face polygon, eroded by one pixel, where ``masks.png`` shows the brick)
are converted to Lab; each colour's Gaussian is fitted to the pixels of all its bricks,
at most ``per_brick`` pixels from each so large bricks do not dominate.

The colour classifier (:func:`fit_classifier`) learns from one colour per face instead: its
median under the frame's camera gains (:func:`~rapnet.perception.colour.palette_gains` over the
frame's faces against the config's models), beside the median of the brick's other visible
pixels and the face's clipped channels, as the pipeline names a located brick.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Optional

import cv2
import numpy as np

from rapnet.errors import DatasetError
from rapnet.perception.colour import (MIN_FACE_PX, balanced_lab, clipped_channels, fit_colour_classifier,
                                      fit_colour_model, palette_gains, to_lab, top_and_side)
from rapnet.perception.config import PerceptionConfig
from rapnet.perception.truth import brick_truths, load_rendered_scene, object_under

__all__ = ["scene_dirs", "collect_colour_pixels", "collect_face_colours", "collect_located_colours", "fit_config",
           "fit_classifier"]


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
    # a classifier learnt under the old models' gains is stale: refit it (--classifier); the colour
    # model names the old palette's plastics, and goes where the new palette has others
    same = base.colour_model is not None and sorted(base.colour_model.classes) == sorted(m.name for m in models)
    return dataclasses.replace(base, colours=models, notes=notes, colour_classifier=None,
                               colour_model=base.colour_model if same else None)


def collect_face_colours(dirs, base: PerceptionConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """What the classifier reads of each labelled brick whose top is at least half visible, as the
    pipeline reads a located one (:func:`~rapnet.perception.pipeline.recoloured`): its top face's
    median colour and the median of the rest of the brick's pixels (its sides; the top's where
    fewer than 10), both as Lab under the frame's gains (from the tops), the top's clipped channels
    (:func:`~rapnet.perception.colour.clipped_channels`), and its colour name.

    Returns:
        (top Lab (N, 3), side Lab (N, 3), clipped bool (N, 3), names).
    """
    models = list(base.colours)
    tops, sides, clips, names = [], [], [], []
    for d in dirs:
        sc = load_rendered_scene(d)
        faces = [(b.colour, *top_and_side(sc.left, f, sc.masks == b.id))
                 for b, f in _faces(sc) if f.sum() >= MIN_FACE_PX]
        if not faces:
            continue
        top = np.array([t for _, t, _ in faces])
        gains = np.ones(3) if base.balance_prior is None else palette_gains(top, models, float(base.balance_prior))
        tops.append(balanced_lab(top, gains))
        sides.append(balanced_lab(np.array([s for _, _, s in faces]), gains))
        clips.append(clipped_channels(top))
        names += [c for c, _, _ in faces]
    if not names:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32), np.zeros((0, 3), bool), names
    return np.concatenate(tops), np.concatenate(sides), np.concatenate(clips), names


def collect_located_colours(dirs, base: PerceptionConfig, method: str, calibration=None,
                            progress: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """What the classifier reads of each brick as the pipeline locates it: the ``method`` preset's
    :class:`~rapnet.perception.pipeline.BrickLocator` (``base``'s thresholds) runs on each labelled
    sample, and every located target of a known colour whose mask lies at least half on one brick
    with a top at least half visible gives that brick's colour to its inputs
    (:func:`~rapnet.perception.pipeline.colour_inputs`: the top face the localisation found, its
    side, the clipped channels, under the gains of the frame's sure bricks). The classifier then
    learns the tops, gains and fragments the pipeline makes, not only the true faces.

    Args:
        calibration: the rig's calibration (a path or a StereoCalibration); None reads the
            ``rig.yaml`` beside each sample folder (where ``rapnet render`` writes it).

    Returns:
        (top Lab (N, 3), side Lab (N, 3), clipped bool (N, 3), names), as :func:`collect_face_colours`.

    Raises:
        DatasetError: no calibration for a sample.
    """
    from tqdm import tqdm

    from rapnet.io import load_calibration
    from rapnet.perception.pipeline import BrickLocator, colour_inputs

    locators: dict = {}

    def locator(d: Path):
        key = None if calibration is not None else d.parent / "rig.yaml"
        if key not in locators:
            if calibration is not None:
                calib = load_calibration(calibration) if isinstance(calibration, (str, Path)) else calibration
            elif key.is_file():
                calib = load_calibration(key)
            else:
                raise DatasetError(f"no rig calibration for {d}: {key} does not exist; pass the rig's YAML (--rig)")
            locators[key] = BrickLocator(base, calib, method)
        return locators[key]

    tops, sides, clips, names = [], [], [], []
    for d in tqdm(dirs, desc="locating", unit="sample", disable=not progress):
        sc = load_rendered_scene(d)
        faces = {b.id: b.colour for b, f in _faces(sc) if f.sum() >= MIN_FACE_PX}
        res = locator(Path(d)).locate(sc.left, sc.right)
        inputs = colour_inputs(res.targets, sc.left, base)
        if inputs is None:
            continue
        for t, top, side, clipped in zip(inputs.targets, inputs.top_lab, inputs.side_lab, inputs.clipped):
            k = object_under(sc.masks, t.detection.mask)[0]
            if k in faces:
                tops.append(top)
                sides.append(side)
                clips.append(clipped)
                names.append(faces[k])
    if not names:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32), np.zeros((0, 3), bool), names
    return np.array(tops, np.float32), np.array(sides, np.float32), np.array(clips, bool), names


def fit_classifier(dirs, base: PerceptionConfig, epochs: int = 800, located: Optional[str] = None,
                   calibration=None, progress: bool = False) -> PerceptionConfig:
    """``base`` with a colour classifier fitted to the labelled faces in ``dirs`` (its colour models kept).

    With ``located`` (a matcher preset), the bricks as that preset's pipeline locates them
    (:func:`collect_located_colours`, ``calibration`` as there) are learnt from beside the true
    faces.

    Raises:
        DatasetError: no face of at least 10 pixels, or faces of colours ``base`` has no model of.
    """
    lab, side, clipped, names = collect_face_colours(dirs, base)
    n_faces = len(names)
    if n_faces < 10:  # before the (long) located pass
        raise DatasetError(f"{n_faces} labelled top faces in {len(dirs)} samples are too few to fit a colour "
                           "classifier (need >= 10)")
    if located is not None:
        more = collect_located_colours(dirs, base, located, calibration, progress)
        lab, side, clipped = (np.concatenate([a, b]) for a, b in zip((lab, side, clipped), more[:3]))
        names = names + more[3]
    unknown = sorted(set(names) - set(base.colour_names))
    if unknown:
        raise DatasetError(f"the labelled bricks have colours {unknown} that the config has no model of; "
                           "fit the models first (`rapnet perception fit` without --classifier)")
    clf = fit_colour_classifier(lab, names, epochs=epochs, names=tuple(base.colour_names), side=side, clipped=clipped)
    pred = [clf.names[i] for i in clf.probabilities(lab, side, clipped).argmax(axis=1)]
    notes = {**base.notes, "classifier_fitted_on": [str(d) for d in dirs][:50], "classifier_samples": len(dirs),
             "classifier_faces": n_faces,
             "classifier_train_accuracy": round(float(np.mean([a == b for a, b in zip(pred, names)])), 4)}
    if located is not None:
        notes.update(classifier_located_with=located, classifier_located_targets=len(names) - n_faces)
    return dataclasses.replace(base, colour_classifier=clf, notes=notes)
