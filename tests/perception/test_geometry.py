"""The tray and its floor from a disparity: walls as long straight runs, floor from the table."""

import cv2
import numpy as np

from rapnet.perception.geometry import TRAY_FILL, Rig, _tray_walls, find_floor, plastic_quad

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


def _two_wall_tray(seed=0, junk=(), left_gap=0):
    """A tray whose walls across the image's rows match as the floor (a rectified rig sees
    hardly any disparity along a row): only its walls up the image, 6 px wide, stand high.
    ``junk``: (x0, y0, x1, y1) runs 4 px wide of guessed disparities on the table at the walls'
    height; ``left_gap``: rows in the middle of the left wall that show the floor (a brick's
    shadow, say)."""
    H, W = 240, 320
    wall_m, floor_m = 0.03, 0.006
    z = np.full((H, W), Z_TABLE)
    x0, y0, x1, y1 = TRAY
    z[y0:y1, x0:x1] = Z_TABLE - floor_m
    z[y0:y1, x0:x0 + 6] = z[y0:y1, x1 - 6:x1] = Z_TABLE - floor_m - wall_m
    if left_gap:
        mid = (y0 + y1) // 2
        z[mid - left_gap // 2:mid + left_gap // 2, x0:x0 + 6] = Z_TABLE - floor_m
    run = np.zeros((H, W), np.uint8)
    for a, b, c, d in junk:
        cv2.line(run, (a, b), (c, d), 1, 4)
    z[run > 0] = Z_TABLE - floor_m - wall_m
    return (F * B / z).astype(np.float32)


def _floor_inside():
    """The floor between the walls, and the table around the tray."""
    x0, y0, x1, y1 = TRAY
    inside = np.zeros((240, 320), bool)
    inside[y0 + 6:y1 - 6, x0 + 6:x1 - 6] = True
    table = np.ones((240, 320), bool)
    table[y0:y1, x0:x1] = False
    return inside, table


def test_a_tray_of_two_walls_and_a_run_on_the_table_is_the_walls_rectangle():
    """The hull of the runs would take in the table up to a run on its texture at the walls'
    height (a wedge); the tray is the rectangle its two walls span."""
    disp = _two_wall_tray(junk=[(250, 55, 315, 5)])
    f = find_floor(disp, Rig(F, B, CX, CY), 0.018, tray_floor_m=0.006)
    assert f is not None and f.tray_found and f.rectangle
    inside, table = _floor_inside()
    assert f.region[inside].mean() > 0.8
    assert not f.region[table].any()


def test_the_wall_pair_whose_floor_is_their_plastic_is_the_tray():
    """A long run on the table beside the right wall pairs with it better than the broken left
    wall does; the image says which pair holds the walls' plastic between them."""
    disp = _two_wall_tray(junk=[(309, 60, 309, 180)], left_gap=30)
    H, W = disp.shape
    image = np.zeros((H, W, 3), np.uint8)
    image[:] = (60, 160, 60)   # a green table
    x0, y0, x1, y1 = TRAY
    image[y0:y1, x0:x1] = (200, 60, 200)   # a magenta tray, floor and walls
    inside, table = _floor_inside()
    rig = Rig(F, B, CX, CY)
    blind = find_floor(disp, rig, 0.018, tray_floor_m=0.006)
    assert blind.rectangle and blind.region[inside].mean() < 0.5   # the right wall and the table's run
    f = find_floor(disp, rig, 0.018, tray_floor_m=0.006, image=image)
    assert f.tray_found and f.rectangle
    assert f.region[inside].mean() > 0.8 and not f.region[table].any()


def test_a_tray_that_shows_one_wall_is_the_hull_of_that_wall_s_plastic():
    """One wall in the disparity spans no rectangle, and the runs' hull would reach a run on
    the table; the pixels of the wall's plastic connected to it are the tray."""
    x0, y0, x1, y1 = TRAY
    disp = _two_wall_tray(junk=[(250, 200, 315, 225)])
    disp[:, x0:x0 + 6] = disp[y0 + 20, x0 + 20]   # the left wall unmatched: floor
    H, W = disp.shape
    image = np.zeros((H, W, 3), np.uint8)
    image[:] = (60, 160, 60)
    image[y0:y1, x0:x1] = (200, 60, 200)
    image[y0 + 30:y0 + 50, x0 + 30:x0 + 70] = (20, 20, 200)   # a red brick on the floor
    rig = Rig(F, B, CX, CY)
    inside, table = _floor_inside()
    blind = find_floor(disp, rig, 0.018, tray_floor_m=0.006)
    assert blind.tray_found and not blind.rectangle and blind.region[table].any()   # the runs' hull
    # the walls' step alone (the tray's plastic quadrilateral aside): the hull of the wall's plastic
    first = (np.array([0.0, 0.0, -1.0]), Z_TABLE)
    h = -(F * B / disp) + Z_TABLE
    hull, rectangle = _tray_walls(h > 0.018, h, 36, first, rig, chroma=image / np.maximum(image.sum(-1, keepdims=True), 1))
    assert hull is not None and not rectangle
    outline = np.zeros((H, W), np.uint8)
    cv2.fillConvexPoly(outline, hull, 1)
    assert outline.astype(bool)[inside].mean() > 0.95 and not outline.astype(bool)[table[:, :] & (np.arange(W) > x1 + 2)].any()
    f = find_floor(disp, rig, 0.018, tray_floor_m=0.006, image=image)
    assert f.tray_found
    assert f.region[inside].mean() > 0.8 and not f.region[table].any()


def _striped_table(H=240, W=320, seed=0):
    """A table of diagonal stripes in two colours, with noise: no colour of it fills a quadrilateral."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W]
    image = np.where(((xx + yy) // 23 % 2 == 0)[..., None], np.array([200, 90, 40]), np.array([60, 170, 60]))
    return np.clip(image + rng.normal(0, 6, (H, W, 3)), 0, 255).astype(np.uint8)


def _plain_tray_image(seed=0):
    """A plain magenta tray on the striped table: its walls' tops lit, their inner faces in shade
    (one plastic: the channels scaled), and bricks of other colours on its floor."""
    image = _striped_table(seed=seed)
    x0, y0, x1, y1 = TRAY
    plastic = np.array([190, 60, 200], np.float64)
    image[y0:y1, x0:x1] = plastic * 0.8
    image[y0:y0 + 6, x0:x1] = image[y0:y1, x0:x0 + 6] = image[y0:y1, x1 - 6:x1] = plastic
    image[y0 + 6:y0 + 16, x0 + 6:x1 - 6] = plastic * 0.45   # the far wall's inner face
    image[y0 + 30:y0 + 50, x0 + 30:x0 + 70] = (20, 20, 200)
    image[y0 + 70:y0 + 86, x0 + 90:x0 + 140] = (30, 200, 230)
    return image


def test_a_plain_tray_whose_walls_the_disparity_misses_is_the_quadrilateral_of_its_plastic():
    """A plain floor and walls along the image's rows leave the disparity nothing to match:
    here it shows the table alone, with speckles. The image shows the tray's plastic,
    lit and in shade, filling a quadrilateral around the bricks."""
    disp = _tray_disparity()
    x0, y0, x1, y1 = TRAY
    disp[y0 - 4:y1 + 4, x0 - 4:x1 + 4] = F * B / Z_TABLE   # no walls, no floor step
    rig = Rig(F, B, CX, CY)
    blind = find_floor(disp, rig, 0.018, tray_floor_m=0.006)
    assert not blind.tray_found
    image = _plain_tray_image()
    quad, fill = plastic_quad(image)
    assert fill >= TRAY_FILL and len(quad) == 4
    assert np.abs(np.sort(quad[:, 0]) - [x0, x0, x1, x1]).max() <= 3
    assert np.abs(np.sort(quad[:, 1]) - [y0, y0, y1, y1]).max() <= 3
    f = find_floor(disp, rig, 0.018, tray_floor_m=0.006, image=image)
    inside, table = _floor_inside()
    assert f.tray_found and f.rectangle and f.from_table
    assert f.region[inside].mean() > 0.95 and not f.region[table].any()


def test_a_table_colour_that_fills_no_quadrilateral_is_no_tray():
    """A round patch of one colour on the table, or a textured table alone: no tray from the image
    (the disparity's walls, where there are any, decide)."""
    image = _striped_table()
    assert plastic_quad(image)[1] < TRAY_FILL
    cv2.circle(image, (160, 120), 70, (190, 60, 200), -1)
    assert plastic_quad(image)[1] < TRAY_FILL
    noise = np.random.default_rng(1).integers(0, 256, (240, 320, 3), dtype=np.uint8)
    assert plastic_quad(noise) == (None, 0.0) or plastic_quad(noise)[1] < TRAY_FILL
    disp = _tray_disparity()
    f = find_floor(disp, Rig(F, B, CX, CY), 0.018, tray_floor_m=0.006, image=image)
    inside, _ = _floor_inside()
    assert f.tray_found and f.region[inside].mean() > 0.8   # the walls in the disparity
