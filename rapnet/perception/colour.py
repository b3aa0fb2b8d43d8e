"""Colour models of brick plastics in CIE Lab, and per-pixel colour classification.

Each colour is a Gaussian in Lab (OpenCV's float Lab: L in [0, 100], a and b about
[-127, 127]) fitted to labelled pixels of rendered or photographed bricks; a pixel takes
the colour of smallest Mahalanobis distance, or none when even that one is farther than
a threshold. Lab has no hue angle, so red needs no wrap-around handling (in HSV red sits
at both ends of the hue axis); :func:`hue_distance_deg` gives the wrapped hue difference
for callers who threshold in HSV.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rapnet.errors import ConfigError, ShapeError

__all__ = ["ColourModel", "to_lab", "chromaticity", "classify_pixels", "fit_colour_model", "hue_distance_deg",
           "PLASTIC_CHROMATICITY"]

#: Chromaticity (each of r, g, b over their sum) within this of a plastic's is that plastic, lit or
#: in shade: shade scales the channels, their ratios stay.
PLASTIC_CHROMATICITY = 0.03


@dataclass(frozen=True)
class ColourModel:
    """A plastic's colour: a Gaussian in Lab.

    Attributes:
        name: colour name (e.g. ``'bright_red'``).
        mean: (3,) Lab mean.
        cov: (3, 3) Lab covariance (symmetric positive definite).
    """

    name: str
    mean: tuple
    cov: tuple

    def __post_init__(self) -> None:
        m = np.asarray(self.mean, np.float64)
        c = np.asarray(self.cov, np.float64)
        if m.shape != (3,) or c.shape != (3, 3) or not (np.all(np.isfinite(m)) and np.all(np.isfinite(c))):
            raise ConfigError(f"colour {self.name!r}: expected a 3-vector mean and 3x3 covariance, "
                              f"got shapes {m.shape} and {c.shape}")
        if not np.allclose(c, c.T, atol=1e-6) or np.linalg.eigvalsh(c).min() <= 0:
            raise ConfigError(f"colour {self.name!r}: covariance must be symmetric positive definite")
        object.__setattr__(self, "mean", tuple(float(v) for v in m))
        object.__setattr__(self, "cov", tuple(tuple(float(v) for v in row) for row in c))

    @property
    def inv_cov(self) -> np.ndarray:
        return np.linalg.inv(np.asarray(self.cov, np.float64))


def to_lab(image: np.ndarray) -> np.ndarray:
    """Lab (float32, H x W x 3) of a BGR uint8 image (OpenCV channel order)."""
    if image.ndim != 3 or image.shape[2] != 3:
        raise ShapeError(f"colour detection needs a BGR image (H, W, 3), got shape {image.shape}")
    img = image.astype(np.float32) / (255.0 if image.dtype == np.uint8 else 1.0)
    return cv2.cvtColor(img, cv2.COLOR_BGR2Lab)


def chromaticity(image: np.ndarray) -> np.ndarray:
    """float32 (..., 3): each pixel's channels over their sum (unchanged by shading)."""
    rgb = image.astype(np.float32)
    return rgb / np.maximum(rgb.sum(axis=-1, keepdims=True), 1.0)


def classify_pixels(lab: np.ndarray, models: list[ColourModel], max_distance: float,
                    where: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Nearest colour model of each pixel by Mahalanobis distance.

    Args:
        lab: float32 (H, W, 3) Lab image.
        models: the colour models (index i in the result = ``models[i]``).
        max_distance: pixels farther than this from every model get label -1.
        where: optional bool (H, W): classify only these pixels (others get -1).

    Returns:
        (labels int16 (H, W), -1 = none; distance float32 (H, W) to the nearest model,
        +inf where not classified).
    """
    H, W = lab.shape[:2]
    labels = np.full((H, W), -1, np.int16)
    dist = np.full((H, W), np.inf, np.float32)
    sel = np.ones((H, W), bool) if where is None else where.astype(bool)
    if not models or not sel.any():
        return labels, dist
    px = lab[sel].astype(np.float64)
    d2 = np.empty((len(models), len(px)))
    for i, m in enumerate(models):
        diff = px - np.asarray(m.mean)
        d2[i] = np.einsum("ni,ij,nj->n", diff, m.inv_cov, diff)
    best = d2.argmin(axis=0)
    bd = np.sqrt(d2[best, np.arange(len(px))])
    labels[sel] = np.where(bd <= max_distance, best, -1).astype(np.int16)
    dist[sel] = bd.astype(np.float32)
    return labels, dist


def fit_colour_model(name: str, lab_pixels: np.ndarray, min_std: float = 1.0) -> ColourModel:
    """A Gaussian fitted to (N, 3) Lab pixels; each axis' std is at least ``min_std``.

    Raises:
        ConfigError: fewer than 10 pixels.
    """
    px = np.asarray(lab_pixels, np.float64).reshape(-1, 3)
    if len(px) < 10:
        raise ConfigError(f"colour {name!r}: {len(px)} labelled pixels are too few to fit (need >= 10)")
    cov = np.cov(px.T) + np.eye(3) * min_std ** 2
    return ColourModel(name, tuple(px.mean(axis=0)), tuple(map(tuple, cov)))


def hue_distance_deg(h1, h2):
    """Hue difference in degrees on the colour circle (0..180), wrapping at 360."""
    d = np.abs(np.asarray(h1, np.float64) - np.asarray(h2, np.float64)) % 360.0
    return np.minimum(d, 360.0 - d)
