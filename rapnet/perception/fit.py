"""Fitting the colour models to labelled images (rendered bin samples are labelled).

For each brick whose top face is at least half visible, the pixels of its top face
(the projected face polygon, eroded by one pixel, where ``masks.png`` shows the brick)
are converted to Lab; each colour's Gaussian is fitted to the pixels of all its bricks,
at most ``per_brick`` pixels from each so large bricks do not dominate.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np

from rapnet.errors import DatasetError
from rapnet.perception.colour import fit_colour_model, to_lab
from rapnet.perception.config import PerceptionConfig
from rapnet.perception.truth import brick_truths, load_rendered_scene

__all__ = ["scene_dirs", "collect_colour_pixels", "fit_config"]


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


def collect_colour_pixels(dirs, per_brick: int = 200, seed: int = 0) -> dict[str, np.ndarray]:
    """colour name -> (N, 3) Lab pixels of bricks' top faces."""
    rng = np.random.default_rng(seed)
    acc: dict[str, list] = {}
    for d in dirs:
        sc = load_rendered_scene(d)
        lab = to_lab(sc.left)
        for b in brick_truths(sc):
            if b.visible_fraction < 0.5:
                continue
            face = np.zeros(sc.masks.shape, np.uint8)
            cv2.fillPoly(face, [np.round(b.polygon_px * 16).astype(np.int32)], 1, shift=4)
            face = cv2.erode(face, np.ones((3, 3), np.uint8)).astype(bool) & (sc.masks == b.id)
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
    return dataclasses.replace(base, colours=models, notes=notes)
