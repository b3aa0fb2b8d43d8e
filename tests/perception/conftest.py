"""Synthetic bin scenes with exact disparity: a plain floor plane and flat-topped bricks."""

import math

import numpy as np
import pytest

from rapnet.perception.colour import ColourModel, to_lab
from rapnet.perception.config import PerceptionConfig
from rapnet.perception.geometry import Rig

F, B, CX, CY = 400.0, 0.06, 159.5, 119.5
Z_FLOOR = 0.40


def brick_poly(centre_xy_m, long_m, short_m, yaw_rad, z):
    """Image corners (4, 2) of a fronto-parallel top face at depth z."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    ax, ay = np.array([c, s]), np.array([-s, c])
    pts = [np.asarray(centre_xy_m) + a * long_m / 2 * ax + b * short_m / 2 * ay
           for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return np.array([[F * p[0] / z + CX, F * p[1] / z + CY] for p in pts])


def _inside(poly, H, W):
    """Pixels whose centre lies inside the convex polygon (as a renderer samples them)."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    inside = np.ones((H, W), bool)
    e1, e2 = poly[1] - poly[0], poly[2] - poly[1]
    sign = np.sign(e1[0] * e2[1] - e1[1] * e2[0])
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        inside &= sign * ((b[0] - a[0]) * (yy - a[1]) - (b[1] - a[1]) * (xx - a[0])) >= 0
    return inside


def synthetic_scene(bricks, size=(320, 240), floor_bgr=(200, 200, 200)):
    """(left BGR, disparity, masks): bricks = [(bgr, centre_xy_m, long_m, short_m, yaw, height_m)]."""
    W, H = size
    img = np.zeros((H, W, 3), np.uint8)
    img[:] = floor_bgr
    disp = np.full((H, W), F * B / Z_FLOOR, np.float32)
    masks = np.zeros((H, W), np.int32)
    for k, (bgr, c, lo, sh, yaw, h) in enumerate(bricks, 1):
        z = Z_FLOOR - h
        poly = brick_poly(c, lo, sh, yaw, z)
        m = _inside(poly, H, W)
        img[m] = bgr
        disp[m] = F * B / z
        masks[m] = k
    return img, disp, masks


@pytest.fixture
def rig():
    return Rig(F, B, CX, CY)


@pytest.fixture
def floor_plane():
    return (np.array([0.0, 0.0, -1.0]), Z_FLOOR)


def config_for(colours: dict, cov=np.eye(3) * 4.0) -> PerceptionConfig:
    """A config whose colour models sit on the given BGR colours (tight Gaussians, or of ``cov``)."""
    models = []
    for name, bgr in colours.items():
        lab = to_lab(np.array([[bgr]], np.uint8))[0, 0]
        models.append(ColourModel(name, tuple(lab), tuple(map(tuple, np.asarray(cov, np.float64)))))
    return PerceptionConfig(colours=tuple(models), z_range_m=(0.3, 0.5), detection_method="sad")
