"""Procedural and photographic textures for domain randomisation.

Every generator takes a seeded ``numpy.random.Generator`` and returns a uint8 RGB image
(S, S, 3) plus a JSON-ready dict of the choices it made. Kinds:

* ``noise``: multi-octave value noise with a random spectral slope, mapped through a
  random colour ramp (fractal, cloud, marble-like).
* ``dead_leaves``: overlapping discs and rectangles with power-law sizes (a scale-free
  model of natural images).
* ``stripes`` / ``checker`` / ``dots``: repeating patterns (the ambiguity stereo must
  resolve from context).
* ``weak``: a near-uniform colour with noise of 1-4 grey levels (plain walls, plastic).
* ``photo``: a crop of a photograph from the image sets packages ship (scikit-image's
  ``skimage/data``, matplotlib's ``sample_data``), randomly scaled, flipped and recoloured.
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

import cv2
import numpy as np

__all__ = ["KINDS", "random_texture", "make_texture", "photo_paths", "weak_texture"]

KINDS = ("noise", "dead_leaves", "stripes", "checker", "dots", "weak", "photo")
_DEFAULT_P = {"noise": 0.22, "dead_leaves": 0.2, "stripes": 0.08, "checker": 0.05, "dots": 0.05,
              "weak": 0.15, "photo": 0.25}

# Photographs shipped in packages; real stereo pairs (motorcycle_*) are left out.
_SKIMAGE = ("astronaut.png", "brick.png", "camera.png", "chelsea.png", "coffee.png", "coins.png",
            "grass.png", "gravel.png", "hubble_deep_field.jpg", "ihc.png", "moon.png", "page.png",
            "retina.jpg", "rocket.jpg", "text.png", "color.png", "cell.png", "logo.png")
_MPL = ("grace_hopper.jpg", "Minduka_Present_Blue_Pack.png", "logo2.png")


def _package_dir(name: str) -> Path | None:
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(list(spec.submodule_search_locations)[0])


@functools.lru_cache(maxsize=1)
def photo_paths() -> tuple[str, ...]:
    """Photographs available offline from installed packages (sorted, may be empty)."""
    found = []
    sk = _package_dir("skimage")
    if sk is not None:
        found += [sk / "data" / n for n in _SKIMAGE]
    mpl = _package_dir("matplotlib")
    if mpl is not None:
        found += [mpl / "mpl-data" / "sample_data" / n for n in _MPL]
    return tuple(str(p) for p in found if p.is_file())  # fixed order: same draws everywhere


@functools.lru_cache(maxsize=32)
def _read_photo(path: str) -> np.ndarray:
    """RGB uint8 of a photograph; PNGs are decoded by Pillow (libpng's iCCP warnings
    on some shipped files would otherwise flood the output), JPEGs by OpenCV."""
    if path.lower().endswith(".png"):
        from PIL import Image

        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))
    img = cv2.imread(path, cv2.IMREAD_COLOR)
    if img is None:
        raise FileNotFoundError(path)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def _colour(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(0, 255, 3)


def _ramp(field: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """Map a field in [0, 1] through a piecewise-linear ramp of ``n`` random colours."""
    cols = np.stack([_colour(rng) for _ in range(n)])
    pos = np.linspace(0, 1, n)
    out = np.stack([np.interp(field, pos, cols[:, c]) for c in range(3)], axis=-1)
    return out


def _noise(rng: np.random.Generator, s: int) -> tuple[np.ndarray, dict]:
    beta = float(rng.uniform(0.5, 2.0))
    base = int(rng.integers(2, 9))
    f = np.zeros((s, s), np.float32)
    cell, amp, octaves = base, 1.0, 0
    while cell <= s:
        g = rng.standard_normal((cell, cell)).astype(np.float32)
        f += amp * cv2.resize(g, (s, s), interpolation=cv2.INTER_CUBIC)
        cell *= 2
        amp *= 2.0 ** (-beta)
        octaves += 1
    if rng.random() < 0.25:  # marble: bands along a noisy coordinate
        f = np.sin(np.linspace(0, rng.uniform(2, 20), s)[None, :] + 3 * f)
    f = (f - f.min()) / max(float(f.max() - f.min()), 1e-6)
    n = int(rng.integers(2, 5))
    return _ramp(f, rng, n), {"beta": round(beta, 4), "base": base, "octaves": octaves, "colours": n}


def _dead_leaves(rng: np.random.Generator, s: int) -> tuple[np.ndarray, dict]:
    img = np.empty((s, s, 3), np.float32)
    img[:] = _colour(rng)
    n = int(rng.integers(150, 600))
    rmin, rmax = 2.0, s / rng.uniform(3, 8)
    alpha = 3.0
    u = rng.random(n)  # radii with density ~ r^-alpha on [rmin, rmax]
    r = (rmin ** (1 - alpha) + u * (rmax ** (1 - alpha) - rmin ** (1 - alpha))) ** (1 / (1 - alpha))
    centres = rng.uniform(0, s, (n, 2))
    rect = rng.random(n) < rng.uniform(0, 0.6)
    cols = rng.uniform(0, 255, (n, 3))
    for k in range(n):
        c = tuple(float(v) for v in cols[k])
        x, y = int(centres[k, 0]), int(centres[k, 1])
        rr = max(1, int(r[k]))
        if rect[k]:
            cv2.rectangle(img, (x - rr, y - rr // 2), (x + rr, y + rr // 2), c, -1)
        else:
            cv2.circle(img, (x, y), rr, c, -1, lineType=cv2.LINE_AA)
    return img, {"shapes": n, "rmax": round(float(rmax), 2)}


def _stripes(rng: np.random.Generator, s: int) -> tuple[np.ndarray, dict]:
    period = float(rng.uniform(3, s / 4))
    angle = float(rng.uniform(0, np.pi))
    yy, xx = np.mgrid[0:s, 0:s].astype(np.float32)
    t = (xx * np.cos(angle) + yy * np.sin(angle)) / period
    sharp = bool(rng.random() < 0.5)
    f = (np.floor(t) % 2).astype(np.float32) if sharp else 0.5 + 0.5 * np.sin(2 * np.pi * t)
    return _ramp(f, rng, 2), {"period_px": round(period, 3), "angle": round(angle, 4), "sharp": sharp}


def _checker(rng: np.random.Generator, s: int) -> tuple[np.ndarray, dict]:
    cells = int(rng.choice([2, 4, 8, 16, 32]))
    yy, xx = np.mgrid[0:s, 0:s]
    f = (((xx * cells) // s + (yy * cells) // s) % 2).astype(np.float32)
    return _ramp(f, rng, 2), {"cells": cells}


def _dots(rng: np.random.Generator, s: int) -> tuple[np.ndarray, dict]:
    cells = int(rng.choice([4, 8, 16]))
    step = s // cells
    img = np.empty((s, s, 3), np.float32)
    img[:] = _colour(rng)
    col = tuple(float(v) for v in _colour(rng))
    rad = max(1, int(step * rng.uniform(0.15, 0.45)))
    for i in range(cells):
        for j in range(cells):
            cv2.circle(img, (j * step + step // 2, i * step + step // 2), rad, col, -1, lineType=cv2.LINE_AA)
    return img, {"cells": cells, "radius_px": rad}


def weak_texture(rng: np.random.Generator, s: int, colour=None) -> tuple[np.ndarray, dict]:
    """A near-uniform texture: ``colour`` (RGB 0..255, random if None) plus faint noise."""
    col = _colour(rng) if colour is None else np.asarray(colour, np.float64)
    amp = float(rng.uniform(0.5, 4.0))
    g = rng.standard_normal((s // 4, s // 4)).astype(np.float32)
    g = cv2.resize(g, (s, s), interpolation=cv2.INTER_CUBIC) + 0.5 * rng.standard_normal((s, s)).astype(np.float32)
    img = col[None, None, :] + amp * g[..., None]
    return img, {"colour": [round(float(c), 2) for c in col], "amplitude": round(amp, 3)}


def _photo(rng: np.random.Generator, s: int) -> tuple[np.ndarray, dict]:
    paths = photo_paths()
    if not paths:
        img, info = _noise(rng, s)
        return img, dict(info, fallback="no photographs installed")
    k = int(rng.integers(len(paths)))
    src = _read_photo(paths[k])
    h, w = src.shape[:2]
    frac = float(rng.uniform(0.25, 1.0))
    side = max(8, int(min(h, w) * frac))
    y0, x0 = int(rng.integers(0, h - side + 1)), int(rng.integers(0, w - side + 1))
    crop = cv2.resize(src[y0:y0 + side, x0:x0 + side], (s, s), interpolation=cv2.INTER_AREA).astype(np.float32)
    if crop.ndim == 2:
        crop = np.repeat(crop[..., None], 3, axis=2)
    flip = int(rng.integers(0, 4))
    crop = np.rot90(crop, flip)
    gains = rng.uniform(0.6, 1.4, 3)
    crop = crop * gains
    return crop, {"file": Path(paths[k]).name, "crop": [x0, y0, side], "rot90": flip,
                  "gains": [round(float(g), 4) for g in gains]}


_GEN = {"noise": _noise, "dead_leaves": _dead_leaves, "stripes": _stripes, "checker": _checker,
        "dots": _dots, "weak": weak_texture, "photo": _photo}


def make_texture(kind: str, rng: np.random.Generator, size: int = 256) -> tuple[np.ndarray, dict]:
    """A texture of ``kind`` (one of :data:`KINDS`): uint8 (size, size, 3) RGB and its choices."""
    if kind not in _GEN:
        from rapnet.errors import ConfigError

        raise ConfigError(f"unknown texture kind {kind!r}; expected one of {', '.join(KINDS)}")
    img, info = _GEN[kind](rng, int(size))
    img = np.ascontiguousarray(np.clip(np.rint(img), 0, 255).astype(np.uint8))
    return img, dict(info, kind=kind)


def random_texture(rng: np.random.Generator, size: int = 256, weights: dict | None = None) -> tuple[np.ndarray, dict]:
    """A texture of a random kind, drawn with ``weights`` (kind -> probability)."""
    w = dict(_DEFAULT_P if weights is None else weights)
    kinds = sorted(w)
    p = np.array([w[k] for k in kinds], np.float64)
    kind = kinds[int(rng.choice(len(kinds), p=p / p.sum()))]
    return make_texture(kind, rng, size)
