"""Procedural stereo pairs: textured slanted planes in layers, with exact disparity.

A fallback and complement to the MuJoCo renders: a slanted background plane and a few
foreground shapes (ellipses and polygons), each a plane ``d = a + b x + c y`` in the left
image with its own texture (multi-scale noise, stripes, weak texture, gradients). The
right view samples each layer where ``x - d(x, y)`` lands (exact inverse of the planar
map), layers composed far to near in both views, so the left disparity is exact and the
occluded pixels are known.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from rapnet.io.datasets import write_scene

__all__ = ["procedural_pair", "write_procedural_dataset"]


def _library_texture(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """A grey texture from the renderer's library (photographs, dead leaves, noise ramps,
    patterns, weak paint), tiled from one square at a random scale, in [0, 1]."""
    import cv2

    from rapnet.render.textures import random_texture

    side = int(rng.integers(128, 385))
    rgb, _ = random_texture(rng, size=side)
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    zoom = float(2.0 ** rng.uniform(-0.5, 1.5))
    grey = cv2.resize(grey, (max(8, int(side * zoom)),) * 2, interpolation=cv2.INTER_LINEAR)
    reps = (h // grey.shape[0] + 1, w // grey.shape[1] + 1)
    return np.tile(grey, reps)[:h, :w]


def _faint_texture(rng: np.random.Generator, h: int, w: int, kind: Optional[str] = None) -> np.ndarray:
    """Texture only a few grey levels deep, in [0, 1]: fine noise or a fabric-like weave on a
    dark to mid surface (a sofa, a cloth), or a strong periodic grating over such noise, where
    only the faint part tells one period from the next. Real scenes have these; plain renders
    and the built-in textures do not, and census reads them at full weight. ``kind`` ('noise',
    'weave', 'grating') is drawn when None."""
    import cv2

    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = rng.uniform(0.04, 0.5)
    depth = rng.uniform(0.004, 0.02)  # 1 to 5 grey levels
    fine = np.zeros((h, w), np.float32)
    for octave in range(int(rng.integers(1, 3))):
        s = float(2.0 ** rng.uniform(0, 1.5))
        small = rng.random((max(2, int(h / s)), max(2, int(w / s)))).astype(np.float32)
        fine += cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR) - 0.5
    fine /= max(float(fine.std()), 1e-6)
    kind = kind or str(rng.choice(["noise", "weave", "grating"]))
    t = base + depth * fine
    if kind == "weave":  # two fine thread directions, unevenly woven
        per, ang = rng.uniform(2.5, 6.0), rng.uniform(0, np.pi)
        u = xx * np.cos(ang) + yy * np.sin(ang)
        v = -xx * np.sin(ang) + yy * np.cos(ang)
        t += depth * (np.sin(2 * np.pi * u / per) * np.sin(2 * np.pi * v / per))
    elif kind == "grating":  # bars near vertical: ambiguous along the rows but for the noise
        per, ang = rng.uniform(4.0, 16.0), rng.uniform(-0.3, 0.3)
        u = xx * np.cos(ang) + yy * np.sin(ang)
        t += rng.uniform(0.08, 0.3) * (0.5 + 0.5 * np.sin(2 * np.pi * u / per))
    grad = (xx / w - 0.5) * rng.uniform(-0.1, 0.1) + (yy / h - 0.5) * rng.uniform(-0.1, 0.1)
    return np.clip(t + grad, 0, 1).astype(np.float32)


def _texture(rng: np.random.Generator, h: int, w: int, library: float = 0.0, faint: float = 0.0) -> np.ndarray:
    import cv2

    if library > 0 and rng.random() < library:
        return _library_texture(rng, h, w)
    if faint > 0 and rng.random() < faint:
        return _faint_texture(rng, h, w)

    kind = rng.choice(["noise", "noise", "stripes", "weak", "blobs"])
    t = np.zeros((h, w), np.float32)
    for octave in range(int(rng.integers(2, 5))):
        s = float(2.0 ** rng.uniform(0, 4))
        small = rng.random((max(2, int(h / s)), max(2, int(w / s)))).astype(np.float32)
        t += cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC) * rng.uniform(0.2, 1.0)
    if kind == "stripes":
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        ang, per = rng.uniform(0, np.pi), rng.uniform(4, 30)
        t += np.sin((xx * np.cos(ang) + yy * np.sin(ang)) * 2 * np.pi / per) * rng.uniform(0.5, 2)
    elif kind == "blobs":
        t = (t > np.median(t)).astype(np.float32) + 0.1 * t
    t = (t - t.min()) / max(float(t.max() - t.min()), 1e-6)
    lo, hi = sorted(rng.uniform(0, 1, 2))
    if kind == "weak":
        c = rng.uniform(0.2, 0.8)
        lo, hi = c - 0.04, c + 0.04
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    grad = (xx / w - 0.5) * rng.uniform(-0.3, 0.3) + (yy / h - 0.5) * rng.uniform(-0.3, 0.3)
    return np.clip(lo + (hi - lo) * t + grad, 0, 1).astype(np.float32)


def _shape_mask(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    import cv2

    m = np.zeros((h, w), np.uint8)
    cx, cy = rng.uniform(0, w), rng.uniform(0, h)
    r = rng.uniform(0.05, 0.3) * min(h, w)
    if rng.random() < 0.5:
        cv2.ellipse(m, (int(cx), int(cy)), (int(r), int(r * rng.uniform(0.3, 1.5))),
                    float(rng.uniform(0, 180)), 0, 360, 1, -1)
    else:
        n = int(rng.integers(3, 8))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        rad = r * rng.uniform(0.4, 1.2, n)
        pts = np.stack([cx + rad * np.cos(ang), cy + rad * np.sin(ang)], 1).astype(np.int32)
        cv2.fillPoly(m, [pts], 1)
    return m.astype(bool)


def procedural_pair(rng: np.random.Generator, height: int = 240, width: int = 320,
                    max_disp: int = 64, n_objects: tuple[int, int] = (2, 7), library: float = 0.0,
                    faint: float = 0.0):
    """One pair.

    Args:
        library: probability that a layer's texture comes from the renderer's texture
            library (:mod:`rapnet.render.textures`: photographs, dead leaves, ...) instead of
            the built-in noise, stripes and weak textures; real scenes look more like the
            former. 0 draws exactly the pairs of earlier versions.
        faint: probability that a layer's texture (if not from the library) is a faint one
            (:func:`_faint_texture`: a few grey levels deep, or a grating over such noise).
            0 draws exactly the pairs of earlier versions.

    Returns:
        left, right (uint8 (H, W)), gt (float32 (H, W) left disparity), nonocc (bool (H, W)).
    """
    import cv2

    h, w = height, width
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    layers = []
    base = rng.uniform(0.5, max_disp * 0.4)
    bx, by = rng.uniform(-0.15, 0.15) * max_disp / w, rng.uniform(-0.3, 0.3) * max_disp / h
    layers.append((np.ones((h, w), bool), (base, bx, by)))
    for _ in range(int(rng.integers(*n_objects))):
        d0 = rng.uniform(base + 2, max_disp * 0.95)
        b, c = rng.uniform(-0.1, 0.1) * d0 / w * 4, rng.uniform(-0.1, 0.1) * d0 / h * 4
        layers.append((_shape_mask(rng, h, w), (d0, b, c)))
    layers[1:] = sorted(layers[1:], key=lambda L: L[1][0])  # background first, then far to near
    left = np.zeros((h, w), np.float32)
    right = np.zeros((h, w), np.float32)
    gt = np.zeros((h, w), np.float32)
    top_l = np.zeros((h, w), np.int32)
    top_r = np.full((h, w), -1, np.int32)
    for i, (mask, (a, b, c)) in enumerate(layers):
        # plane centred on the image: d = a + b (x - w/2) + c (y - h/2)
        d = a + b * (xx - w / 2) + c * (yy - h / 2)
        tex = _texture(rng, h, w + max_disp, library, faint)
        # texture lives in left coordinates shifted by max_disp (so x - d >= -max_disp samples it)
        left = np.where(mask, tex[:, max_disp:], left)
        gt = np.where(mask, d, gt)
        top_l = np.where(mask, i, top_l)
        # right pixel xr shows the layer point x with x - d(x) = xr: solve the planar map
        denom = 1.0 - b
        xs = (xx + a - b * w / 2 + c * (yy - h / 2)) / denom
        mx, my = xs.astype(np.float32), yy
        if i == 0:  # the background plane extends beyond the left image
            m_r = np.ones((h, w), bool)
        else:
            m_r = cv2.remap(mask.astype(np.float32), mx, my, cv2.INTER_NEAREST, borderValue=0) > 0.5
        t_r = cv2.remap(tex, mx + max_disp, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        right = np.where(m_r, t_r, right)
        top_r = np.where(m_r, i, top_r)
    xr = np.rint(xx - gt).astype(np.int64)
    xr = np.where(xr < w, xr, -1)
    inside = xr >= 0
    seen = np.zeros((h, w), bool)
    rows = np.broadcast_to(np.arange(h)[:, None], (h, w))
    seen[inside] = top_r[rows[inside], xr[inside]] == top_l[inside]
    to8 = lambda a: np.clip(a * 255.0 + 0.5, 0, 255).astype(np.uint8)  # noqa: E731
    ok = seen & inside & (gt >= 0) & (gt < max_disp)
    gt = np.where((gt >= 0) & (gt < max_disp), gt, np.nan).astype(np.float32)
    return to8(left), to8(right), gt, ok


def write_procedural_dataset(root: str | Path, n: int, seed: int = 0, height: int = 240,
                             width: int = 320, max_disp: int = 64, progress: bool = False,
                             library: float = 0.0, faint: float = 0.0) -> Path:
    """Write ``n`` procedural scenes in the rapnet layout under ``root`` (``library``, ``faint``:
    see :func:`procedural_pair`). Scenes already written are kept (a run resumes), since each
    pair is drawn from its own seed."""
    root = Path(root)
    it = range(n)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="procedural pairs", unit="pair")
    for i in it:
        out = root / f"proc{i:05d}"
        if (out / "meta.json").is_file():  # written last by write_scene
            continue
        rng = np.random.default_rng([seed, i])
        left, right, gt, nonocc = procedural_pair(rng, height, width, max_disp, library=library, faint=faint)
        write_scene(out, left, right, gt, nonocc, {"ndisp": max_disp, "procedural": True, "seed": [seed, i],
                                                   "library": library, "faint": faint})
    return root
