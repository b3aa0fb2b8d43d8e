import dataclasses
import math

import cv2
import numpy as np

from rapnet.perception.colour import chromaticity, to_lab
from rapnet.perception.detect import ColourShapeDetector
from rapnet.perception.geometry import Floor, Rig, find_floor
from rapnet.perception.pipeline import BrickLocator
from rapnet.perception.types import Status
from rapnet.types import StereoCalibration

from .conftest import B, F, config_for, synthetic_scene

RED, BLUE = (20, 20, 200), (200, 60, 10)


def _floor(disp):
    f = find_floor(disp, Rig(F, B, 159.5, 119.5))
    assert f is not None
    return f


def test_detects_colour_and_box():
    img, disp, masks = synthetic_scene([(RED, (0.02, 0.0), 0.0318, 0.0158, 0.4, 0.0096),
                                        (BLUE, (-0.03, 0.02), 0.0158, 0.0078, -0.2, 0.0096)])
    cfg = config_for({"bright_red": RED, "bright_blue": BLUE})
    dets = ColourShapeDetector(cfg, _floor(disp)).detect(img, disp)
    assert sorted(d.colour for d in dets) == ["bright_blue", "bright_red"]
    for d in dets:
        k = 1 if d.colour == "bright_red" else 2
        iou = (d.mask & (masks == k)).sum() / (d.mask | (masks == k)).sum()
        assert iou > 0.8


def test_unknown_colour_is_flagged():
    img, disp, masks = synthetic_scene([((20, 200, 20), (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0096)])
    dets = ColourShapeDetector(config_for({"bright_red": RED}), _floor(disp)).detect(img, disp)
    assert len(dets) == 1 and dets[0].status == Status.UNKNOWN_COLOUR and "colour" in dets[0].reason


def test_touching_same_colour_bricks_at_two_heights_are_split():
    # a 2x4 lying on the floor and a 1x2 on top of it (one colour, 9.6 mm higher)
    img, disp, masks = synthetic_scene([(RED, (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0096),
                                        (RED, (0.006, 0.0), 0.0158, 0.0078, 0.0, 0.0192)])
    dets = ColourShapeDetector(config_for({"bright_red": RED}), _floor(disp)).detect(img, disp)
    assert len(dets) == 2


def test_two_bricks_of_one_colour_in_an_l_at_one_height_are_cut_at_its_corner():
    # a 2x4 and a second 2x4 across its end, touching: one blob, one height, one centre line
    # for the watershed (both 2 studs wide), a deep concave corner where they meet
    yaw = 0.3
    c, s = math.cos(yaw), math.sin(yaw)
    bx, by = 0.0080, 0.0238   # the second brick's centre in the first's frame (mm / 1000)
    img, disp, masks = synthetic_scene([(RED, (0.0, 0.0), 0.0318, 0.0158, yaw, 0.0096),
                                        (RED, (c * bx - s * by, s * bx + c * by), 0.0318, 0.0158,
                                         yaw + math.pi / 2, 0.0096)])
    dets = ColourShapeDetector(config_for({"bright_red": RED}), _floor(disp)).detect(img, disp)
    assert len(dets) == 2
    for k in (1, 2):
        best = max((d.mask & (masks == k)).sum() / (d.mask | (masks == k)).sum() for d in dets)
        assert best > 0.8


def test_empty_tray_gives_no_targets():
    img, disp, _ = synthetic_scene([])
    dets = ColourShapeDetector(config_for({"bright_red": RED}), _floor(disp)).detect(img, disp)
    assert dets == []


def test_locator_without_rectification_gives_status_not_positions():
    img, disp, _ = synthetic_scene([(RED, (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0096)])
    c = StereoCalibration.ideal(320, 240, 70.0, 0.06)
    raw = StereoCalibration(c.K1, c.D1, c.K2, c.D2, c.R, c.T, c.image_size)  # no R1, P1 ...
    loc = BrickLocator(config_for({"bright_red": RED}), raw, "sad")
    res = loc.locate(img, img)
    assert res.targets and all(t.status == Status.NO_CALIBRATION and t.centre_cam_m is None for t in res.targets)
    assert "rectif" in res.targets[0].reason


def test_locator_end_to_end_on_a_synthetic_pair():
    # the right view of a fronto-parallel scene: each pixel shifted by its disparity
    bricks = [(RED, (0.01, 0.0), 0.0318, 0.0158, math.radians(30), 0.0096)]
    img, disp, masks = synthetic_scene(bricks)
    rng = np.random.default_rng(1)
    tex = rng.integers(-25, 25, img.shape[:2] + (1,))
    img = np.clip(img.astype(int) + tex, 0, 255).astype(np.uint8)
    H, W = disp.shape
    xs = np.arange(W)[None, :] - disp  # x_right = x_left - d: sample the left image forwards
    right = np.zeros_like(img)
    for y in range(H):
        order = np.argsort(disp[y])  # nearer pixels (larger d) painted last
        xr = np.round(xs[y, order]).astype(int)
        ok = (xr >= 0) & (xr < W)
        right[y, xr[ok]] = img[y, order[ok]]
    calib = StereoCalibration.ideal(W, H, 2 * math.degrees(math.atan(W / 2 / F)), B)
    loc = BrickLocator(config_for({"bright_red": RED}), calib, "sad")
    res = loc.locate(img, right)
    ok = [t for t in res.targets if t.ok]
    assert len(ok) == 1 and ok[0].detection.size == "2x4"
    assert abs(ok[0].centre_cam_m[2] - (0.4 - 0.0096)) < 0.004


def _plain_floor(disp, noise_px, seed=0):
    """A Floor over the whole image whose heights come from ``disp`` with floor pixels' disparities guessed."""
    from .conftest import Z_FLOOR

    rng = np.random.default_rng(seed)
    noisy = disp.copy()
    floor = np.isclose(disp, F * B / Z_FLOOR)
    # blobs of wrong disparities (as SGM spreads its guesses), not pixel noise an opening removes
    field = cv2.resize(rng.uniform(-noise_px, noise_px, (12, 16)).astype(np.float32), disp.shape[::-1],
                       interpolation=cv2.INTER_CUBIC)
    noisy[floor] += field[floor]
    rig = Rig(F, B, 159.5, 119.5)
    from rapnet.perception.geometry import plane_height, points_from_disparity

    plane = (np.array([0.0, 0.0, -1.0]), Z_FLOOR)
    h = plane_height(points_from_disparity(noisy, rig), plane).astype(np.float32)
    return Floor(plane, np.ones(disp.shape, bool), h, True), noisy


def test_plain_floor_is_segmented_by_colour_not_by_guessed_heights():
    # a textureless floor's disparities are guesses (here +-2 px: +-12 mm): no phantom bricks
    img, disp, masks = synthetic_scene([(RED, (0.02, 0.0), 0.0318, 0.0158, 0.4, 0.0096),
                                        (BLUE, (-0.03, 0.02), 0.0158, 0.0078, -0.2, 0.0096)])
    floor, noisy = _plain_floor(disp, 2.0)
    cfg = config_for({"bright_red": RED, "bright_blue": BLUE})
    dets = ColourShapeDetector(cfg, floor).detect(img, noisy)
    assert sorted(d.colour for d in dets) == ["bright_blue", "bright_red"]


def test_brick_coloured_patch_at_floor_level_is_not_a_brick():
    # a red sticker on the floor (height 0) next to a real red brick
    img, disp, masks = synthetic_scene([(RED, (0.02, 0.0), 0.0318, 0.0158, 0.4, 0.0096),
                                        (RED, (-0.03, 0.02), 0.0318, 0.0158, -0.2, 0.0)])
    floor, noisy = _plain_floor(disp, 0.0)
    dets = ColourShapeDetector(config_for({"bright_red": RED}), floor).detect(img, noisy)
    assert len(dets) == 1 and (dets[0].mask & (masks == 1)).sum() > 0.8 * (masks == 1).sum()


def _with_heights(floor, mask, values):
    h = floor.height.copy()
    h[mask] = values
    return Floor(floor.plane, floor.region, h, floor.tray_found, floor.known)


def test_impossible_heights_are_not_counted_against_a_brick():
    # the matcher's guesses on a plain top: 60 % of it far below the floor, the rest at its true height
    img, disp, masks = synthetic_scene([(RED, (0.0, 0.0), 0.0318, 0.0158, 0.3, 0.0096)])
    floor, noisy = _plain_floor(disp, 0.0)
    m = masks == 1
    vals = np.where(np.random.default_rng(0).random(int(m.sum())) < 0.6, -0.08, 0.0096).astype(np.float32)
    dets = ColourShapeDetector(config_for({"bright_red": RED}), _with_heights(floor, m, vals)).detect(img, noisy)
    assert len(dets) == 1 and dets[0].colour == "bright_red"


def test_recheck_keeps_a_brick_the_detection_disparity_puts_on_the_floor():
    img, disp, masks = synthetic_scene([(RED, (0.02, 0.0), 0.0318, 0.0158, 0.4, 0.0096),
                                        (RED, (-0.03, 0.02), 0.0318, 0.0158, -0.2, 0.0)])
    floor, noisy = _plain_floor(disp, 0.0)
    brick = masks == 1
    flat = _with_heights(floor, brick, 0.0)  # the full-frame match has the floor's disparity on its top
    cfg = config_for({"bright_red": RED})
    assert ColourShapeDetector(cfg, flat).detect(img, noisy) == []
    calls = []

    def recheck(mask):  # a finer match: the true heights
        calls.append(int(mask.sum()))
        return floor.height

    dets = ColourShapeDetector(cfg, flat, recheck).detect(img, noisy)
    assert len(calls) == 2  # both blobs looked flat; only the brick is lifted by the finer heights
    assert len(dets) == 1 and (dets[0].mask & brick).sum() > 0.8 * brick.sum()


def test_recheck_height_keeps_a_smooth_side_face_measured_low():
    """A brick on its side whose ROI heights come out ~3 mm (its smooth face filled in from the
    floor) is kept at recheck_height_mm 2; a red mark on the floor (heights ~0.5 mm) is not."""
    import dataclasses

    img, disp, masks = synthetic_scene([(RED, (0.02, 0.0), 0.0318, 0.0096, 0.4, 0.0078),
                                        (RED, (-0.03, 0.02), 0.0318, 0.0158, -0.2, 0.0)])
    floor, noisy = _plain_floor(disp, 0.0)
    brick, mark = masks == 1, masks == 2
    flat = _with_heights(floor, brick, 0.0)

    def recheck(mask):
        h = np.full(mask.shape, np.nan, np.float32)
        h[brick], h[mark] = 0.003, 0.0005
        return h

    cfg = config_for({"bright_red": RED})
    assert cfg.recheck_height_mm is None and ColourShapeDetector(cfg, flat, recheck).detect(img, noisy) == []
    dets = ColourShapeDetector(dataclasses.replace(cfg, recheck_height_mm=2.0), flat, recheck).detect(img, noisy)
    assert len(dets) == 1 and (dets[0].mask & brick).sum() > 0.8 * brick.sum()


def test_recheck_height_above_min_height_is_refused():
    import pytest

    from rapnet.errors import ConfigError
    from rapnet.perception.config import PerceptionConfig

    with pytest.raises(ConfigError, match="recheck_height_mm"):
        PerceptionConfig(recheck_height_mm=6.0)


def _floor_coloured_brick_scene():
    """A grey floor with a red brick and a brick of the floor's own grey, whose studs and shaded
    side are the only things that set it apart, and a thin dark scratch on the floor."""
    from .conftest import Z_FLOOR, brick_poly

    grey = (200, 200, 200)
    img, disp, masks = synthetic_scene([(RED, (0.03, 0.02), 0.0318, 0.0158, 0.4, 0.0096),
                                        (grey, (-0.03, -0.01), 0.0318, 0.0158, 0.2, 0.0096)], floor_bgr=grey)
    z = Z_FLOOR - 0.0096
    poly = brick_poly((-0.03, -0.01), 0.0318, 0.0158, 0.2, z)
    cv2.line(img, tuple(np.round(poly[2]).astype(int)), tuple(np.round(poly[3]).astype(int)), (120, 120, 120), 2)
    centre = poly.mean(axis=0)
    for a in (-0.375, -0.125, 0.125, 0.375):  # the 2 x 4 studs of the top face
        for b in (-0.25, 0.25):
            p = centre + a * (poly[1] - poly[0]) + b * (poly[2] - poly[1])
            cv2.circle(img, tuple(np.round(p).astype(int)), 2, (150, 150, 150), 1)
    cv2.line(img, (40, 200), (90, 204), (150, 150, 150), 1)  # a scratch on the floor
    return img, disp, masks, grey


def test_a_brick_of_the_floor_colour_is_found_by_its_outline():
    import dataclasses

    img, disp, masks, grey = _floor_coloured_brick_scene()
    floor, noisy = _plain_floor(disp, 0.0)
    cfg = config_for({"bright_red": RED, "light_grey": grey})

    def recheck(mask):  # finer heights: the true ones
        return floor.height

    base = ColourShapeDetector(cfg, floor, recheck).detect(img, noisy)
    assert [d.colour for d in base] == ["bright_red"]  # the grey brick is floor-coloured: not seen
    dets = ColourShapeDetector(dataclasses.replace(cfg, floor_edge=45.0), floor, recheck).detect(img, noisy)
    assert sorted(d.colour for d in dets) == ["bright_red", "light_grey"]
    grey_det = next(d for d in dets if d.colour == "light_grey")
    brick = masks == 2
    assert (grey_det.mask & brick).sum() > 0.6 * brick.sum()
    assert (grey_det.mask & ~brick).sum() < 0.2 * grey_det.mask.sum()


def test_a_floor_coloured_brick_joined_to_a_line_across_the_floor_is_its_own_outline():
    """A dark line on the floor (a wall's foot, a shadow's edge) that touches the floor-coloured
    brick's outline joins the two in one group of gradients, whose hull spans the floor: mostly
    floor, the finer heights do not lift it, and the brick is lost. Given the focal length, a hull
    larger than any brick can look is not taken as one: the brick is found by the area its closed
    outline encloses, and no detection reaches over the floor."""
    import dataclasses

    from .conftest import Z_FLOOR, brick_poly

    img, disp, masks, grey = _floor_coloured_brick_scene()
    poly = np.round(brick_poly((-0.03, -0.01), 0.0318, 0.0158, 0.2, Z_FLOOR - 0.0096)).astype(np.int32)
    cv2.polylines(img, [poly], True, (150, 150, 150), 1)  # its edges
    corner = tuple(poly[np.argmin(poly[:, 0])])  # from its leftmost corner, away from it
    cv2.line(img, corner, (15, 225), (120, 120, 120), 2)
    cv2.line(img, (15, 225), (15, 30), (120, 120, 120), 2)
    floor, noisy = _plain_floor(disp, 0.0)
    cfg = dataclasses.replace(config_for({"bright_red": RED, "light_grey": grey}), floor_edge=45.0)
    brick = masks == 2

    def recheck(mask):  # the true heights
        return floor.height

    def grey_masks(dets):
        return [d.mask for d in dets if d.colour == "light_grey"]

    assert grey_masks(ColourShapeDetector(cfg, floor, recheck).detect(img, noisy)) == []
    found = grey_masks(ColourShapeDetector(cfg, floor, recheck, focal_px=F).detect(img, noisy))
    assert len(found) == 1
    assert (found[0] & brick).sum() > 0.6 * brick.sum()
    near = cv2.dilate(brick.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)  # its drawn edges
    assert (found[0] & ~near).sum() < 0.05 * found[0].sum()  # at most the line's foot at the corner


def test_the_largest_brick_bounds_a_blob_at_the_nearest_reachable_depth():
    from rapnet.perception.detect import largest_brick_px

    cfg = config_for({"bright_red": RED})
    n = largest_brick_px(cfg, F)
    # a 2x6 (47.8 x 15.8 mm, 9.6 mm thick) at 0.3 m under a 400 px focal length: its box, half again
    assert n == math.ceil(1.5 * (0.0478 + 0.0096) * (0.0158 + 0.0096) * (F / 0.3) ** 2)
    assert largest_brick_px(dataclasses.replace(cfg, sizes=("1x2",)), F) < n / 2


def test_floor_edges_without_height_are_not_bricks():
    """The outline candidates need the finer heights: the same scene with the grey brick at floor
    level (a print on the floor) and the scratch give no extra detection, nor without a recheck."""
    import dataclasses

    img, disp, masks, grey = _floor_coloured_brick_scene()
    floor, noisy = _plain_floor(disp, 0.0)
    cfg = dataclasses.replace(config_for({"bright_red": RED, "light_grey": grey}), floor_edge=45.0)
    flat = _with_heights(floor, masks == 2, 0.0)

    def recheck(mask):
        return flat.height

    assert [d.colour for d in ColourShapeDetector(cfg, flat, recheck).detect(img, noisy)] == ["bright_red"]
    assert [d.colour for d in ColourShapeDetector(cfg, floor).detect(img, noisy)] == ["bright_red"]


def test_floor_edge_must_be_positive():
    import pytest

    from rapnet.errors import ConfigError
    from rapnet.perception.config import PerceptionConfig

    with pytest.raises(ConfigError, match="floor_edge"):
        PerceptionConfig(floor_edge=0.0)


def test_a_lighter_brick_of_the_floor_chroma_is_not_floor():
    """A light grey brick on a mid grey floor (the same chroma, 29 L* lighter, as a tan brick on
    an olive floor): shading darkens a floor, it does not light it up, so the brick is a brick."""
    floor_bgr, light = (100, 100, 100), (175, 175, 175)
    img, disp, masks = synthetic_scene([(light, (0.0, 0.0), 0.0318, 0.0158, 0.3, 0.0096)], floor_bgr=floor_bgr)
    floor, noisy = _plain_floor(disp, 0.0)
    dets = ColourShapeDetector(config_for({"light_grey": light}), floor).detect(img, noisy)
    brick = masks == 1
    assert len(dets) == 1 and (dets[0].mask & brick).sum() > 0.9 * brick.sum()


def test_a_step_the_finer_heights_do_not_show_does_not_cut_a_brick():
    """A plain 2x6 top where the detection disparity shows a false 10 mm step on a patch of it
    (a smooth face it cannot match) stays one brick when the ROI heights are flat; a 1x2 really
    on a 2x4 is cut where both show the step."""
    img, disp, masks = synthetic_scene([(RED, (0.0, 0.0), 0.0478, 0.0158, 0.2, 0.0096)])
    floor = _floor(disp)
    brick = masks == 1
    ys, xs = np.nonzero(brick)
    inner = cv2.erode(brick.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    false_step = inner & (np.abs(np.arange(brick.shape[1]) - xs.mean()) < 8)[None, :]  # a patch inside the top
    stepped = _with_heights(floor, false_step, 0.0196)
    cfg = config_for({"bright_red": RED})

    def flat(mask):
        return floor.height

    assert len(ColourShapeDetector(cfg, stepped).detect(img, disp)) == 2
    dets = ColourShapeDetector(cfg, stepped, flat).detect(img, disp)
    assert len(dets) == 1 and (dets[0].mask & brick).sum() > 0.9 * brick.sum()

    img, disp, masks = synthetic_scene([(RED, (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0096),
                                        (RED, (0.006, 0.0), 0.0158, 0.0078, 0.0, 0.0192)])
    floor = _floor(disp)

    def true(mask):
        return floor.height

    assert len(ColourShapeDetector(cfg, floor, true).detect(img, disp)) == 2


def test_a_brick_standing_against_a_wall_is_found_over_the_walls_inner_face():
    """A known tray's region stops at the floor's edge; a brick standing against the far wall shows
    its top over the wall's inner face, in the view into the tray (``Floor.inside``). The inner
    face (the floor's plastic in shade, 10 mm up the wall) is no brick; the brick is found whole."""
    tan = (80, 141, 177)
    img, disp, masks = synthetic_scene([(RED, (0.0, -0.025), 0.0158, 0.0096, 0.0, 0.0318)], floor_bgr=tan)
    floor, _ = _plain_floor(disp, 0.0)
    brick = masks == 1
    ys = np.nonzero(brick)[0]
    edge = int(ys.mean())                    # the floor's far edge in the image runs through the brick
    wall = np.zeros(brick.shape, bool)
    wall[edge - 40:edge] = True
    img[wall & ~brick] = (np.array(tan) * 0.4).astype(np.uint8)   # the inner face, in shade
    h = floor.height.copy()
    h[wall & ~brick] = 0.010
    region = np.zeros(brick.shape, bool)
    region[edge:] = True
    inside = region | wall
    cfg = config_for({"bright_red": RED})
    cut = Floor(floor.plane, region, h, True, known=True)
    dets = ColourShapeDetector(cfg, cut).detect(img, disp)
    assert len(dets) == 1 and (dets[0].mask & brick).sum() < 0.7 * brick.sum()
    whole = Floor(floor.plane, region, h, True, known=True, inside=inside)
    dets = ColourShapeDetector(cfg, whole).detect(img, disp)
    assert len(dets) == 1 and dets[0].colour == "bright_red"
    assert (dets[0].mask & brick).sum() > 0.9 * brick.sum() and not (dets[0].mask & wall & ~brick).any()


def test_a_bricks_shadow_on_a_plain_floor_is_floor():
    """Shade shrinks the floor's Lab chroma with its lightness (tan: b* 37 lit, 25 in shade), so a
    shadow fails the chroma test; its chromaticity is the floor's, and it stays out of the brick."""
    tan = (80, 141, 177)
    img, disp, masks = synthetic_scene([(RED, (0.0, 0.0), 0.0318, 0.0158, 0.3, 0.0096)], floor_bgr=tan)
    brick = masks == 1
    shadow = np.roll(brick, (10, -12), axis=(0, 1)) & ~brick
    img[shadow] = (np.array(tan) * 0.6).astype(np.uint8)
    floor, noisy = _plain_floor(disp, 0.0)
    h = floor.height.copy()
    h[shadow] = 0.0096   # a plain floor's guessed disparities: the shadow read at the brick's height
    dets = ColourShapeDetector(config_for({"bright_red": RED}), Floor(floor.plane, floor.region, h, True)).detect(img, disp)
    assert len(dets) == 1 and (dets[0].mask & brick).sum() > 0.9 * brick.sum()
    assert (dets[0].mask & shadow).sum() < 0.05 * shadow.sum()


def test_an_unlit_shadow_is_no_black_brick_and_a_lit_black_brick_is():
    """A deep shadow on a plain floor is pitch black (every channel 0), and a plain floor's
    guessed disparities may lift it: it shows no colour, so it is no claim of a black brick. A
    black brick in the light (its channels about 30) is one."""
    tan, black = (80, 141, 177), (30, 30, 30)
    img, disp, masks = synthetic_scene([(RED, (0.02, 0.0), 0.0318, 0.0158, 0.3, 0.0096),
                                        (black, (-0.03, 0.02), 0.0318, 0.0158, -0.2, 0.0096)], floor_bgr=tan)
    shadow = np.zeros(masks.shape, bool)
    shadow[150:175, 40:80] = True
    shadow &= masks == 0
    img[shadow] = 0
    floor, _ = _plain_floor(disp, 0.0)
    h = floor.height.copy()
    h[shadow] = 0.0096   # read at a brick's height
    cfg = config_for({"bright_red": RED, "black": black}, cov=np.diag([190.0, 26.0, 23.0]))  # the shipped black's spread
    dets = ColourShapeDetector(cfg, Floor(floor.plane, floor.region, h, True)).detect(img, disp)
    ok = sorted(d.colour for d in dets if d.status == Status.OK)
    assert ok == ["black", "bright_red"]
    lit = next(d for d in dets if d.colour == "black")
    assert (lit.mask & (masks == 2)).sum() > 0.9 * (masks == 2).sum()
    dark = [d for d in dets if (d.mask & shadow).sum() > 0.5 * d.mask.sum()]
    assert len(dark) == 1 and dark[0].status == Status.UNKNOWN_COLOUR and "too dark" in dark[0].reason


def test_a_brick_unlike_a_known_plain_floor_is_kept_where_no_match_lifts_it():
    """A plain red brick on its side whose detection disparity and ROI heights both read the floor
    (its long edges along the rows): over an estimated floor it cannot be told from a print and is
    dropped; over a known floor its chroma, far from the floor's, keeps it. A lit patch of the
    floor's chroma (28 L* lighter, white by its colour model) stays floor-level noise on both."""
    import dataclasses

    grey, white = (150, 150, 150), (230, 230, 230)
    img, disp, masks = synthetic_scene([(RED, (0.02, 0.0), 0.0318, 0.0096, 0.05, 0.0078),
                                        (white, (-0.03, 0.02), 0.0318, 0.0158, -0.2, 0.0)], floor_bgr=grey)
    floor, noisy = _plain_floor(disp, 0.0)
    brick = masks == 1
    flat = _with_heights(floor, brick, 0.0)

    def recheck(mask):  # the finer match reads the floor too
        return flat.height

    cfg = config_for({"bright_red": RED, "white": white})
    assert ColourShapeDetector(cfg, flat, recheck).detect(img, noisy) == []
    known = dataclasses.replace(flat, known=True)
    dets = ColourShapeDetector(cfg, known, recheck).detect(img, noisy)
    assert [d.colour for d in dets] == ["bright_red"]
    assert (dets[0].mask & brick).sum() > 0.8 * brick.sum()


def _floor_of(region):
    H, W = region.shape
    return Floor((np.array([0.0, 0.0, -1.0]), 0.4), region, np.zeros((H, W), np.float32), True)


def test_a_crowded_plain_floor_is_plain_and_a_textured_one_is_not():
    """Bricks lying end to end cut a plain floor into a few pieces, none of which spans the tray's
    middle on its own; together they do. A texture's patches of one colour may span it too, but
    as many small pieces."""
    H, W = 240, 320
    region = np.zeros((H, W), bool)
    region[20:220, 20:300] = True
    crowded = np.zeros((H, W, 3), np.uint8)
    crowded[:] = (180, 120, 60)
    crowded[20:220, 170:184] = (20, 20, 200)   # bricks end to end across the floor, both ways
    crowded[110:124, 20:300] = (200, 60, 10)
    det = ColourShapeDetector(config_for({"bright_red": RED, "bright_blue": BLUE}), _floor_of(region))
    like = det._floor_model(to_lab(crowded), chromaticity(crowded))
    assert like is not None and like[40:100, 30:160].all()   # plain: the floor between the bricks is floor

    rng = np.random.default_rng(0)
    textured = np.zeros((H, W, 3), np.uint8)
    textured[:] = (180, 120, 60)
    for _ in range(800):   # blobs of two other colours over the floor colour
        c = (int(rng.integers(0, W)), int(rng.integers(0, H)))
        cv2.circle(textured, c, int(rng.integers(4, 12)), (60, 180, 120) if rng.random() < 0.5 else (90, 60, 160), -1)
    assert det._floor_model(to_lab(textured), chromaticity(textured)) is None


def test_bricks_beyond_a_row_of_bricks_near_a_wall_are_looked_for_where_the_floor_between_is_at_floor_height():
    """A row of bricks across the tray cuts off a strip of floor, less than a tenth of the rest: the
    bricks in that strip are in the tray, and found, where the strip's heights agree with the
    floor's. A floor-coloured area whose heights scatter (a tray's lit rim, the table beyond it)
    does not widen the search."""
    H, W = 240, 320
    region = np.zeros((H, W), bool)
    region[20:220, 20:300] = True
    img = np.zeros((H, W, 3), np.uint8)
    img[:] = (180, 120, 60)
    img[20:220, 264:276] = BLUE    # the row of bricks: the strip beyond it is 0.09 of the floor
    img[90:130, 282:294] = RED     # a brick in the strip
    tops = np.zeros((H, W), bool)
    tops[20:220, 264:276] = tops[90:130, 282:294] = True
    rng = np.random.default_rng(0)
    cfg = config_for({"bright_red": RED, "bright_blue": BLUE})
    found = {}
    for case, strip_spread in (("at floor height", 0.001), ("scattered", 0.04)):
        h = rng.normal(0.0, 0.001, (H, W)).astype(np.float32)
        h[:, 276:] = rng.normal(0.0, strip_spread, (H, W - 276))
        h[tops] = 0.0096
        floor = Floor((np.array([0.0, 0.0, -1.0]), 0.4), region, h, True)
        found[case] = sorted(d.colour for d in ColourShapeDetector(cfg, floor).detect(img))
    assert found["at floor height"] == ["bright_blue", "bright_red"]
    assert "bright_red" not in found["scattered"]


def test_a_small_piece_between_two_bricks_of_different_plastics_does_not_join_them():
    """Two touching bricks, yellow and red, with a sliver of a third label (a shaded edge) along
    their border: the sliver joins one of them, not both into one blob."""
    from rapnet.perception.detect import _colour_pieces

    H, W = 60, 100
    yellow, red, edge = (20, 200, 220), (20, 20, 200), (60, 60, 90)
    img = np.zeros((H, W, 3), np.uint8)
    img[10:50, 10:48] = yellow
    img[10:50, 52:90] = red
    img[10:50, 48:52] = edge   # 160 px, below the 200 px minimum
    lab = to_lab(img)
    blob = np.zeros((H, W), bool)
    blob[10:50, 10:90] = True
    labels = np.full((H, W), -1, np.int32)
    labels[10:50, 10:48], labels[10:50, 52:90], labels[10:50, 48:52] = 0, 1, 2
    parts = _colour_pieces(blob, labels, lab, merge_de=15.0, min_area=200)
    assert len(parts) == 2
    assert sum(p.sum() for p in parts) == blob.sum()
    assert all(not (p[20, 20] and p[20, 80]) for p in parts)   # yellow and red apart


def test_brick_colours_are_decided_under_the_models_lighting_not_the_cameras():
    colours = {"bright_yellow": (55, 205, 242), "orange": (24, 138, 254), "bright_blue": (191, 85, 0),
               "bright_green": (74, 159, 75), "white": (242, 243, 242)}
    cfg = config_for(colours, cov=np.diag([60.0, 25.0, 25.0]))   # broad models, as fitted over many exposures
    names = ["bright_yellow", "bright_blue", "bright_green", "white"]
    img, disp, masks = synthetic_scene([(colours[n], (-0.045 + 0.03 * k, 0.0), 0.0238, 0.0158, 0.0, 0.0096)
                                        for k, n in enumerate(names)], floor_bgr=(120, 120, 120))
    seen = np.clip(img * np.array([1.0, 0.72, 1.0]), 0, 255).astype(np.uint8)  # a camera short of green

    def colours_found(c):
        dets = ColourShapeDetector(c, _floor(disp)).detect(seen, disp)
        return sorted((int(np.bincount(masks[d.mask]).argmax()), d.colour) for d in dets)

    plain = colours_found(dataclasses.replace(cfg, balance_prior=None))
    assert dict(plain).get(1) != "bright_yellow"        # the yellow brick passes for orange (or for no plastic)
    assert colours_found(cfg) == [(k + 1, n) for k, n in enumerate(names)]


def test_touching_bricks_of_two_greens_are_two_and_a_shaded_brick_is_one():
    bright, dark = (74, 159, 75), (65, 120, 35)   # Delta E 20 apart: within merge_delta_e 25
    cfg = dataclasses.replace(config_for({"bright_green": bright, "dark_green": dark}), merge_delta_e=25.0)
    img, disp, masks = synthetic_scene([(bright, (0.0, -0.0040), 0.0318, 0.0079, 0.0, 0.0096),
                                        (dark, (0.0, 0.0040), 0.0318, 0.0079, 0.0, 0.0096)])
    dets = ColourShapeDetector(cfg, _floor(disp)).detect(img, disp)
    assert sorted(d.colour for d in dets) == ["bright_green", "dark_green"]
    # one brick, half of it in shade (its chromaticity the lit half's): one detection
    img, disp, masks = synthetic_scene([(bright, (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0096)])
    ys, xs = np.nonzero(masks == 1)
    shade = (masks == 1) & (np.arange(img.shape[1])[None, :] > np.median(xs))
    img[shade] = np.rint(img[shade] * 0.8).astype(np.uint8)
    dets = ColourShapeDetector(cfg, _floor(disp)).detect(img, disp)
    assert len(dets) == 1 and (dets[0].mask & (masks == 1)).sum() > 0.9 * (masks == 1).sum()
