"""Generated stereo pairs with exact ground truth for the hard cases of the RAP course.

Each scene is a few planes seen by an ideal rectified rig: a slanted background plane,
a fronto-parallel rectangle and a slanted rectangle in front of it. A plane is described
in the left image by ``d(x, y) = a*x + b*y + c`` and carries a texture painted in left
image coordinates, so both views are sampled *exactly*:

* left pixel ``(x, y)`` shows the nearest plane (largest d) whose support covers it;
* right pixel ``(u, y)`` sees on plane ``p`` the point ``x = (u + b*y + c) / (1 - a)``
  (from ``u = x - d(x, y)``); the nearest plane covering that point wins.

Textures are smooth images (bilinear between grid samples) on a grid wider than the
picture, so the right view samples the same continuous texture as the left. Ground truth
is the winning plane's d at each left pixel; ``nonocc`` marks left pixels whose right
projection lies inside the image and shows the same plane.

Scenes of the ``robustness`` suite: ``textured`` (control), ``repeating`` (a periodic
grating along the epipolar lines), ``weak-texture`` (low-contrast noise), and
``exposure-gain`` / ``exposure-offset`` / ``exposure-gamma`` (the textured scene with one
photometric change applied to the right view only). Deterministic by seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rapnet.errors import ConfigError
from rapnet.io import StereoSample

__all__ = ["Plane", "SUITES", "ROBUSTNESS_SCENES", "render_planes", "apply_exposure",
           "robustness_suite", "make_suite"]


@dataclass(frozen=True)
class Plane:
    """A textured plane: ``d = a*x + b*y + c`` (px) over a left-image box (inclusive px bounds).

    ``texture`` is float32 (H, W + 2*pad), left-image column ``x`` at index ``x + pad``.
    """

    a: float
    b: float
    c: float
    box: tuple[float, float, float, float]  # x0, y0, x1, y1 in left-image pixels
    texture: np.ndarray
    pad: int

    def __post_init__(self) -> None:
        if not self.a < 0.5:
            raise ConfigError(f"plane slope a must be < 0.5 (px/px), got {self.a}")


def _covers(p: Plane, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    x0, y0, x1, y1 = p.box
    return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)


def _front(planes: list[Plane], xs: list[np.ndarray], y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest covering plane per pixel (-1 none) and its disparity."""
    best = np.full(y.shape, -1, np.int32)
    dbest = np.full(y.shape, -np.inf)
    for i, (p, x) in enumerate(zip(planes, xs)):
        d = p.a * x + p.b * y + p.c
        win = _covers(p, x, y) & (d > dbest)
        best[win], dbest[win] = i, d[win]
    return best, dbest


def _sample(p: Plane, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    mx = (x + p.pad).astype(np.float32)
    return cv2.remap(p.texture, mx, y.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REFLECT)


def render_planes(planes: list[Plane], width: int, height: int):
    """Render both views of ``planes`` exactly.

    Returns:
        (left, right, gt, nonocc): float32 (H, W) images in the texture's units, float32
        (H, W) left disparity, bool (H, W) visible in both views.
    """
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    owner, gt = _front(planes, [x] * len(planes), y)
    if (owner < 0).any():
        raise ConfigError("the planes do not cover the left image (add a background plane)")
    left = np.zeros((height, width), np.float32)
    for i, p in enumerate(planes):
        sel = owner == i
        left[sel] = _sample(p, x, y)[sel]
    # right view: pixel u sees on plane p the left-image point x = (u + b*y + c) / (1 - a)
    xr = [(x + p.b * y + p.c) / (1.0 - p.a) for p in planes]
    rowner, _ = _front(planes, xr, y)
    right = np.zeros((height, width), np.float32)
    for i, p in enumerate(planes):
        sel = rowner == i
        right[sel] = _sample(p, xr[i], y)[sel]
    # non-occluded: the right projection lies in the image and shows the same plane there
    u = x - gt
    back = [(u + p.b * y + p.c) / (1.0 - p.a) for p in planes]
    seen, _ = _front(planes, back, y)
    nonocc = (u >= 0) & (u <= width - 1) & (seen == owner)
    return left, right, gt.astype(np.float32), nonocc


def _noise_texture(rng: np.random.Generator, shape, mean: float, std: float) -> np.ndarray:
    """Smooth two-scale noise with the given mean and standard deviation."""
    fine = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), 1.5)
    coarse = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), 4.0)
    t = fine / fine.std() + 0.7 * coarse / coarse.std()
    return (mean + std * t / t.std()).astype(np.float32)


def _grating(rng: np.random.Generator, shape, mean: float, period: float) -> np.ndarray:
    """A vertical sinusoidal grating (period px along x) with faint noise."""
    xs = np.arange(shape[1], dtype=np.float32)
    wave = np.sin(2 * np.pi * xs / period + rng.uniform(0, 2 * np.pi))[None, :]
    faint = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), 1.0)
    return (mean + 50.0 * wave + 2.0 * faint / faint.std()).astype(np.float32)


def _geometry(rng: np.random.Generator, width: int, height: int, ndisp: int) -> list[dict]:
    """Three planes, disparities within [0.1, 0.75) * ndisp: background, slab, slanted box.

    The fronto-parallel slab has an integer disparity, so its pixels match exactly.
    """
    lo, hi = 0.1 * ndisp, 0.75 * ndisp
    bw, bh = rng.uniform(0.25, 0.35) * width, rng.uniform(0.3, 0.45) * height
    bx, by = rng.uniform(0.35, 0.55) * width, rng.uniform(0.1, 0.25) * height
    sx, sy = rng.uniform(0.05, 0.2) * width, rng.uniform(0.45, 0.55) * height
    sw, sh = rng.uniform(0.3, 0.4) * width, rng.uniform(0.3, 0.4) * height
    slope = rng.uniform(0.04, 0.08)
    return [
        dict(a=(0.25 * (hi - lo)) / width, b=(0.15 * (hi - lo)) / height, c=lo,
             box=(-np.inf, -np.inf, np.inf, np.inf)),
        dict(a=0.0, b=0.0, c=float(round(hi - 0.2 * (hi - lo))), box=(bx, by, bx + bw, by + bh)),
        dict(a=slope, b=0.0, c=lo + 0.55 * (hi - lo) - slope * sx, box=(sx, sy, sx + sw, sy + sh)),
    ]


def _textured_planes(geom: list[dict], kind: str, rng, shape, pad: int) -> list[Plane]:
    planes = []
    for i, g in enumerate(geom):
        mean = (110.0, 150.0, 90.0)[i]
        if kind == "repeating":
            tex = _grating(rng, shape, mean, period=(9.0, 11.0, 8.0)[i])
        elif kind == "weak":
            tex = _noise_texture(rng, shape, 128.0 + (0.0, 3.0, -3.0)[i], 1.5)
        else:
            tex = _noise_texture(rng, shape, mean, 30.0)
        planes.append(Plane(texture=tex, pad=pad, **g))
    return planes


def apply_exposure(img: np.ndarray, gain: float = 1.0, offset: float = 0.0,
                   gamma: float = 1.0) -> np.ndarray:
    """``255 * ((gain * img + offset) / 255) ** gamma``, clipped to [0, 255] (float32 in, float32 out)."""
    v = np.clip(gain * img.astype(np.float32) + offset, 0.0, 255.0)
    return (255.0 * (v / 255.0) ** gamma).astype(np.float32)


EXPOSURES = {
    "exposure-gain": dict(gain=1.4),
    "exposure-offset": dict(offset=35.0),
    "exposure-gamma": dict(gamma=0.6),
}
ROBUSTNESS_SCENES = ("textured", "repeating", "weak-texture", *EXPOSURES)


def _u8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def robustness_suite(seed: int = 0, width: int = 320, height: int = 240,
                     ndisp: int = 48, noise: float = 1.0) -> list[StereoSample]:
    """The robustness scenes as grey uint8 samples with exact ground truth.

    All scenes share one geometry (drawn from ``seed``), so they differ only by texture
    or exposure. Both views then get independent camera noise (Gaussian, ``noise`` grey
    levels), without which weak texture would still match perfectly. ``meta`` holds the
    planes, the exposure applied to the right view and the noise-free float images under
    ``"float_left"``/``"float_right"``.
    """
    rng = np.random.default_rng(seed)
    geom = _geometry(rng, width, height, ndisp)
    pad = ndisp + 2
    shape = (height, width + 2 * pad)
    tex_seed = int(rng.integers(2**31))
    nrng = np.random.default_rng([tex_seed, 99])
    out = []
    for name in ROBUSTNESS_SCENES:
        kind = {"repeating": "repeating", "weak-texture": "weak"}.get(name, "noise")
        trng = np.random.default_rng([tex_seed, ("noise", "repeating", "weak").index(kind)])
        planes = _textured_planes(geom, kind, trng, shape, pad)
        left, right, gt, nonocc = render_planes(planes, width, height)
        exposure = EXPOSURES.get(name, {})
        if exposure:
            right = apply_exposure(right, **exposure)
        meta = {"suite": "robustness", "seed": seed, "exposure_right": exposure, "noise": noise,
                "planes": [dict(g) for g in geom], "float_left": left, "float_right": right}
        nl, nr = noise * nrng.standard_normal((2, height, width)).astype(np.float32)
        out.append(StereoSample(_u8(left + nl), _u8(right + nr), gt, nonocc, ndisp, name,
                                "robustness", meta))
    return out


SUITES = {"robustness": robustness_suite}


def make_suite(name: str, seed: int = 0) -> list[StereoSample]:
    """The samples of suite ``name`` (see :data:`SUITES`)."""
    if name not in SUITES:
        raise ConfigError(f"unknown suite {name!r}; known suites: {', '.join(sorted(SUITES))}")
    return SUITES[name](seed=seed)
