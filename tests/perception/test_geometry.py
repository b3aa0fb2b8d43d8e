"""The tray and its floor from a disparity: walls as long straight runs, floor from the table."""

import cv2
import numpy as np

from rapnet.perception.geometry import Rig, find_floor

from .conftest import B, CX, CY, F

Z_TABLE = 0.40
TRAY = (80, 60, 240, 180)  # x0, y0, x1, y1 of the walls' outer edge in the image


def _tray_disparity(seed=0, floor_m=0.006, wall_m=0.03, noise_blobs=25):
    """A fronto-parallel table at Z_TABLE, a tray floor ``floor_m`` above it inside walls ``wall_m`` high,
    and blobs of guessed (too near) disparities on the table outside the tray."""
    H, W = 240, 320
    z = np.full((H, W), Z_TABLE)
    x0, y0, x1, y1 = TRAY
    z[y0:y1, x0:x1] = Z_TABLE - wall_m - floor_m
    z[y0 + 6:y1 - 6, x0 + 6:x1 - 6] = Z_TABLE - floor_m
    disp = (F * B / z).astype(np.float32)
    rng = np.random.default_rng(seed)
    out = np.zeros((H, W), np.uint8)
    for _ in range(noise_blobs):  # speckles: round blobs, no long straight runs
        c = (int(rng.integers(0, W)), int(rng.integers(0, H)))
        cv2.circle(out, c, int(rng.integers(3, 9)), 1, -1)
    out[y0 - 4:y1 + 4, x0 - 4:x1 + 4] = 0
    disp[out > 0] = F * B / (Z_TABLE - 0.05)
    return disp


def test_tray_region_from_walls_ignores_table_speckles():
    disp = _tray_disparity()
    f = find_floor(disp, Rig(F, B, CX, CY), 0.018, tray_floor_m=0.006)
    assert f is not None and f.tray_found
    x0, y0, x1, y1 = TRAY
    inside = np.zeros(disp.shape, bool)
    inside[y0 + 6:y1 - 6, x0 + 6:x1 - 6] = True
    assert f.region[inside].mean() > 0.8  # most of the floor
    assert not f.region[~inside].any() or f.region[~inside].mean() < 0.02  # none of the table


def test_floor_is_the_table_raised_by_tray_floor():
    disp = _tray_disparity(floor_m=0.006)
    f = find_floor(disp, Rig(F, B, CX, CY), 0.018, tray_floor_m=0.006)
    n, c = f.plane
    assert abs(abs(n[2]) - 1.0) < 1e-3 and abs(c - (Z_TABLE - 0.006)) < 5e-4
    assert f.from_table and f.exact and not f.known  # a measured plane: heights above it are exact
    # without tray_floor_m the floor is fitted inside the tray: here (exact disparities) the same plane
    g = find_floor(disp, Rig(F, B, CX, CY), 0.018)
    assert abs(g.plane[1] - (Z_TABLE - 0.006)) < 5e-4
    assert not g.exact  # a fit to a (maybe plain) floor's own disparities


def test_no_walls_no_tray():
    disp = np.full((240, 320), F * B / Z_TABLE, np.float32)
    f = find_floor(disp, Rig(F, B, CX, CY), 0.018, tray_floor_m=0.006)
    assert f is not None and not f.tray_found and f.region.all() and not f.exact
