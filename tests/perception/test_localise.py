import math

import numpy as np
import pytest

from rapnet.perception.config import PerceptionConfig
from rapnet.perception.localise import brick_faces, decide_size, face_outline, measure_brick, yaw_mod
from rapnet.perception.types import Status

from .conftest import Z_FLOOR, synthetic_scene


def test_brick_faces_cover_the_three_orientations():
    faces = brick_faces("2x4")
    assert np.allclose(faces[0], (0.0318, 0.0158, 0.0096))
    assert len(faces) == 3 and len(brick_faces("2x2")) == 2


@pytest.mark.parametrize("size,face", [("2x4", 0), ("1x2", 1), ("2x6", 0), ("1x4", 1)])
def test_decide_size_known_faces(size, face):
    f = brick_faces(size)[face]
    lo, sh = face_outline(f)
    got, _, err = decide_size(lo + 0.0005, sh - 0.0005, f[2], PerceptionConfig().sizes, 0.004)
    assert got == size and err < 0.001


def test_a_brick_on_its_side_is_measured_with_its_studs_in_its_outline():
    # a 1x4 on its side: 31.8 mm by 9.6 mm of body and 1.7 mm of studs pointing sideways, read
    # 1.5 mm wide, and a thickness read between its own 7.8 mm and an upright brick's 9.6 mm;
    # the body alone (31.8 x 9.6) would put it nearer an upright 2x4 (31.8 x 15.8)
    assert face_outline(brick_faces("1x4")[1]) == pytest.approx((0.0318, 0.0113))
    got, face, _ = decide_size(0.0318, 0.0128, 0.0093, PerceptionConfig().sizes, 0.005)
    assert got == "1x4" and face[2] == pytest.approx(0.0078)


def test_decide_size_rejects_a_non_brick():
    assert decide_size(0.08, 0.05, 0.02, PerceptionConfig().sizes, 0.004)[0] is None


@pytest.mark.parametrize("yaw_deg", [0.0, 25.0, -60.0])
def test_measure_brick_known_answer(rig, floor_plane, yaw_deg):
    long_m, short_m, h = 0.0318, 0.0158, 0.0096
    img, disp, masks = synthetic_scene([((0, 0, 200), (0.01, -0.005), long_m, short_m, math.radians(yaw_deg), h)])
    m = measure_brick(masks == 1, disp, rig, floor_plane, PerceptionConfig(), None)
    assert m.status == Status.OK, m.reason
    assert m.size == "2x4"
    z = Z_FLOOR - h
    assert np.allclose(m.centre_cam_m, [0.01, -0.005, z], atol=0.0007)
    assert abs(m.footprint_m[0] - long_m) < 0.0015 and abs(m.footprint_m[1] - short_m) < 0.0015  # 1.5 px
    assert abs(math.degrees(yaw_mod(m.yaw_cam_rad - math.radians(yaw_deg), math.pi))) < 2.0
    assert abs(m.height_above_floor_m - h) < 0.0005
    assert np.all(m.sigma_m > 0) and np.all(m.sigma_m < 0.005)


def test_square_brick_yaw_is_mod_90(rig, floor_plane):
    img, disp, masks = synthetic_scene([((0, 200, 0), (0.0, 0.0), 0.0158, 0.0158, math.radians(70), 0.0096)])
    m = measure_brick(masks == 1, disp, rig, floor_plane, PerceptionConfig(), None)
    assert m.size == "2x2"
    assert -math.pi / 4 <= m.yaw_cam_rad < math.pi / 4
    assert abs(math.degrees(yaw_mod(m.yaw_cam_rad - math.radians(70), math.pi / 2))) < 3.0


def test_outliers_in_the_disparity_are_rejected(rig, floor_plane):
    img, disp, masks = synthetic_scene([((0, 0, 200), (0.0, 0.0), 0.0318, 0.0158, 0.3, 0.0096)])
    rng = np.random.default_rng(0)
    ys, xs = np.nonzero(masks == 1)
    pick = rng.choice(len(ys), len(ys) // 10, replace=False)
    disp[ys[pick], xs[pick]] += rng.uniform(-8, 8, len(pick)).astype(np.float32)
    m = measure_brick(masks == 1, disp, rig, floor_plane, PerceptionConfig(), None)
    assert m.status == Status.OK and m.size == "2x4"
    assert abs(m.centre_cam_m[2] - (Z_FLOOR - 0.0096)) < 0.001


def test_no_valid_disparity(rig, floor_plane):
    img, disp, masks = synthetic_scene([((0, 0, 200), (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0096)])
    disp[masks == 1] = np.nan
    m = measure_brick(masks == 1, disp, rig, floor_plane, PerceptionConfig(), None)
    assert m.status == Status.NO_DISPARITY and m.centre_cam_m is None and "disparity" in m.reason


def test_cut_by_border(rig, floor_plane):
    img, disp, masks = synthetic_scene([((0, 0, 200), (-0.15, 0.0), 0.0318, 0.0158, 0.0, 0.0096)])
    assert (masks == 1)[:, 0].any()
    m = measure_brick(masks == 1, disp, rig, floor_plane, PerceptionConfig(), None)
    assert m.status == Status.CUT_BY_BORDER and m.centre_cam_m is None


def test_mask_with_holes_is_filled(rig, floor_plane):
    img, disp, masks = synthetic_scene([((0, 0, 200), (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0096)])
    mask = masks == 1
    ys, xs = np.nonzero(mask)
    cy, cx = int(ys.mean()), int(xs.mean())
    mask[cy - 3:cy + 3, cx - 6:cx + 6] = False  # a hole (studs' glare, a failed pixel)
    m = measure_brick(mask, disp, rig, floor_plane, PerceptionConfig(), None)
    assert m.status == Status.OK and m.size == "2x4"


def test_a_known_floor_gives_the_thickness_of_a_brick_on_it(rig, floor_plane):
    """A 1x4 on its side (31.8 x 9.6 mm at 7.8 mm) whose surroundings read 8 mm too low (a
    noisy floor around it) looks like a 2x4 on its side (15.8 mm thick) by the step to its
    ring; over a known floor its height above the floor is its thickness."""
    long_m, short_m, h = 0.0318, 0.0096, 0.0078
    img, disp, masks = synthetic_scene([((0, 0, 200), (0.0, 0.0), long_m, short_m, 0.2, h)])
    height = np.where(masks == 1, h, -0.008).astype(np.float32)
    cfg = PerceptionConfig()
    estimated = measure_brick(masks == 1, disp, rig, floor_plane, cfg, height)
    assert estimated.size == "2x4"
    known = measure_brick(masks == 1, disp, rig, floor_plane, cfg, height, exact_floor=True)
    assert known.status == Status.OK and known.size == "1x4"
    assert known.thickness_m == pytest.approx(h, abs=0.0005)


def test_a_high_top_over_a_known_floor_still_uses_the_step_to_its_ring(rig, floor_plane):
    """A 2x4 upright on another brick (top 19.2 mm): the height is not its thickness."""
    img, disp, masks = synthetic_scene([((0, 0, 200), (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0192)])
    height = np.where(masks == 1, 0.0192, 0.0096).astype(np.float32)
    m = measure_brick(masks == 1, disp, rig, floor_plane, PerceptionConfig(), height, exact_floor=True)
    assert m.size == "2x4" and m.thickness_m == pytest.approx(0.0096, abs=0.0005)


def test_a_known_floor_bounds_the_thickness_by_the_height_above_it(rig, floor_plane):
    """A 1x2 standing on its end (9.6 x 7.8 mm face, top 15.8 mm above the floor) whose
    surroundings read 10 mm below the floor (a plain floor's guessed disparities): by the
    step to its ring it is 25.8 mm thick and looks like a 2x4 on its end; over a known floor
    nothing lies below the floor, so it is at most 15.8 mm thick."""
    img, disp, masks = synthetic_scene([((0, 0, 200), (0.0, 0.0), 0.0096, 0.0078, 0.4, 0.0158)])
    height = np.where(masks == 1, 0.0158, -0.010).astype(np.float32)
    cfg = PerceptionConfig()
    estimated = measure_brick(masks == 1, disp, rig, floor_plane, cfg, height)
    assert estimated.thickness_m == pytest.approx(0.0258, abs=0.0005)
    known = measure_brick(masks == 1, disp, rig, floor_plane, cfg, height, exact_floor=True)
    assert known.status == Status.OK and known.size == "1x2"
    assert known.thickness_m == pytest.approx(0.0158, abs=0.0005)


def test_a_brick_standing_on_its_end_among_others_takes_its_whole_height(rig, floor_plane):
    """A 2x6 standing on its end (15.8 x 9.6 mm face, top 47.8 mm above the floor) amid a ring of
    bricks 16 mm high: the step to the ring (31.8 mm) makes it a 2x4 on its end; over a known
    floor its whole height is the other reading, and the 2x6 fits it exactly."""
    img, disp, masks = synthetic_scene([((0, 0, 200), (0.0, 0.0), 0.0158, 0.0096, 0.4, 0.0478)])
    height = np.where(masks == 1, 0.0478, 0.016).astype(np.float32)
    cfg = PerceptionConfig()
    assert measure_brick(masks == 1, disp, rig, floor_plane, cfg, height).size == "2x4"
    known = measure_brick(masks == 1, disp, rig, floor_plane, cfg, height, exact_floor=True)
    assert known.status == Status.OK and known.size == "2x6"
    assert known.thickness_m == pytest.approx(0.0478, abs=0.0005)


def test_a_top_below_its_thickness_over_a_known_floor_is_raised_onto_it(rig, floor_plane):
    """A 1x4 on its side (31.8 x 9.6 mm, 7.8 mm thick) whose smooth face the matcher puts
    4 mm above the floor: over a known floor its top face is moved up to 7.8 mm, along the
    viewing ray; an estimated floor leaves the measured top alone."""
    from rapnet.perception.geometry import plane_height

    img, disp, masks = synthetic_scene([((0, 0, 200), (0.01, 0.005), 0.0318, 0.0096, 0.3, 0.004)])
    cfg = PerceptionConfig()
    known = measure_brick(masks == 1, disp, rig, floor_plane, cfg, exact_floor=True)
    assert known.status == Status.OK and known.size == "1x4"
    assert float(plane_height(known.centre_cam_m, floor_plane)) == pytest.approx(0.0078, abs=1e-6)
    assert known.height_above_floor_m == pytest.approx(0.0078) and known.thickness_m == pytest.approx(0.0078)
    est = measure_brick(masks == 1, disp, rig, floor_plane, cfg)
    assert float(plane_height(est.centre_cam_m, floor_plane)) == pytest.approx(0.004, abs=0.0005)
    ray = est.centre_cam_m / np.linalg.norm(est.centre_cam_m)     # the same viewing ray, nearer the camera
    assert known.centre_cam_m / np.linalg.norm(known.centre_cam_m) == pytest.approx(ray, abs=1e-9)
    assert np.linalg.norm(known.centre_cam_m) < np.linalg.norm(est.centre_cam_m)


def _box_view(centre_xy_m, long_m, short_m, yaw_rad, height_m, sides: str):
    """(mask, disparity) of a box standing on the floor plane of ``synthetic_scene``'s rig, top face
    and the side faces the camera sees, as a colour segmentation gives them. ``sides``: "exact"
    (each side face at its own depth) or "top" (a smooth matcher's: the top's disparity)."""
    import cv2

    from .conftest import B, CX, CY, F, _inside

    H, W = 240, 320
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    ax, ay = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    base = np.array([centre_xy_m[0], centre_xy_m[1], Z_FLOOR])
    corners = [base + a * long_m / 2 * ax + b * short_m / 2 * ay for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    top = [p - np.array([0, 0, height_m]) for p in corners]
    proj = lambda p: np.array([F * p[0] / p[2] + CX, F * p[1] / p[2] + CY])
    hull = cv2.convexHull(np.array([proj(p) for p in corners + top], np.float32)).reshape(-1, 2)
    mask = _inside(hull.astype(np.float64), H, W)  # pixel centres inside, as a renderer samples them
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    rays = np.stack([(xx - CX) / F, (yy - CY) / F, np.ones_like(xx)], -1)
    depth = np.full((H, W), np.inf)
    for k in range(4):  # the four vertical sides: a ray meets the side's plane at t = (q . n) / (ray . n)
        q0, q1 = corners[k], corners[(k + 1) % 4]
        nrm = np.cross(q1 - q0, [0.0, 0.0, 1.0])
        t = (q0 @ nrm) / np.where(np.abs(rays @ nrm) > 1e-12, rays @ nrm, np.nan)
        p = rays * t[..., None]
        along = (p - q0) @ (q1 - q0) / ((q1 - q0) @ (q1 - q0))
        on = (along >= 0) & (along <= 1) & (p[..., 2] >= Z_FLOOR - height_m) & (p[..., 2] <= Z_FLOOR)
        depth = np.where(on & (t < depth), p[..., 2], depth)
    z_top = Z_FLOOR - height_m
    depth = np.where(_inside(np.array([proj(p) for p in top]), H, W), z_top, depth)
    z = np.where(np.isfinite(depth), depth, z_top) if sides == "exact" else np.full((H, W), z_top)
    disp = np.where(mask, F * B / z, np.nan).astype(np.float32)
    return mask, disp


@pytest.mark.parametrize("sides", ["exact", "top"])
def test_the_side_faces_seen_off_axis_are_not_the_top_face(rig, floor_plane, sides):
    """A 2x4 lying 10 cm off the camera's axis: its mask (a colour's) takes in the two sides that
    face the camera, 9.6 mm deep, which reach about 0.11 * 9.6 / 0.39 = 2.7 mm beyond the top's
    edges once lifted onto the top plane. The footprint and centre are the top face's all the same,
    whether the matcher reads the sides at their own depths or (smoothing) at the top's."""
    long_m, short_m, h, xy = 0.0318, 0.0158, 0.0096, (0.08, 0.07)
    mask, disp = _box_view(xy, long_m, short_m, 0.3, h, sides)
    m = measure_brick(mask, disp, rig, floor_plane, PerceptionConfig(), None, exact_floor=True)
    assert m.status == Status.OK and m.size == "2x4"
    assert m.footprint_m[0] == pytest.approx(long_m, abs=0.001)
    assert m.footprint_m[1] == pytest.approx(short_m, abs=0.001)
    assert np.allclose(m.centre_cam_m, [xy[0], xy[1], Z_FLOOR - h], atol=0.001)


@pytest.mark.parametrize("exact", [False, True])
def test_a_brick_across_the_radius_far_off_axis_is_sized_by_its_outline_and_doubted(rig, floor_plane, exact):
    """A 1x4 14 cm off the camera's axis, its short side along the radius: a smooth matcher gives
    its camera-facing side the top's disparity, so the pixels on the top plane measure it about
    4 mm too wide and fit a 2x4, or (where the thickness counts less) a 1x4 on its side, studs and
    all; its outline less that side fits the upright 1x4, and the two readings' disagreement is the
    measurement's doubt. Nearer the axis they agree, and there is none."""
    xy = (0.11, 0.09)
    mask, disp = _box_view(xy, 0.0318, 0.0078, math.atan2(xy[1], xy[0]) + math.pi / 2, 0.0096, "top")
    height = np.where(mask, 0.0096, 0.0).astype(np.float32)
    m = measure_brick(mask, disp, rig, floor_plane, PerceptionConfig(), height, exact_floor=exact)
    assert m.status == Status.OK and m.size == "1x4"
    assert "fits 1x4 upright" in m.doubt
    assert m.doubt.endswith("top plane 2x4 upright" if exact else "top plane 1x4 on its side")
    assert m.footprint_m[1] == pytest.approx(0.0078, abs=0.0012)
    near = (0.06, 0.04)
    mask, disp = _box_view(near, 0.0318, 0.0078, math.atan2(near[1], near[0]) + math.pi / 2, 0.0096, "top")
    m = measure_brick(mask, disp, rig, floor_plane, PerceptionConfig(), np.where(mask, 0.0096, 0.0).astype(np.float32),
                      exact_floor=exact)
    assert m.size == "1x4" and m.doubt == ""


def test_the_unary_winners_move_a_top_that_sgm_pulled_towards_the_floor(rig, floor_plane):
    h = 0.0096
    img, disp, masks = synthetic_scene([((0, 0, 200), (0.0, 0.0), 0.0318, 0.0158, 0.3, h)])
    mask = masks == 1
    truth = disp.copy()
    # SGM's pull: the top reads 0.4 px towards the floor; the cost's own winners are right on
    # average but noisy, and a fifth of them are lost to another disparity
    rng = np.random.default_rng(1)
    pulled = np.where(mask, truth - 0.4, truth).astype(np.float32)
    unary = (truth + rng.normal(0, 0.3, truth.shape)).astype(np.float32)
    ys, xs = np.nonzero(mask)
    lost = rng.choice(len(ys), len(ys) // 5, replace=False)
    unary[ys[lost], xs[lost]] += rng.choice([-6.0, 5.0], len(lost)).astype(np.float32)
    cfg = PerceptionConfig()
    low = measure_brick(mask, pulled, rig, floor_plane, cfg, None)
    moved = measure_brick(mask, pulled, rig, floor_plane, cfg, None, unary=np.where(mask, unary, np.nan))
    assert low.status == moved.status == Status.OK and moved.size == "2x4"
    z = Z_FLOOR - h
    assert low.centre_cam_m[2] - z > 0.0015                 # the pull: about 1.9 mm deeper at 0.4 m
    assert abs(moved.centre_cam_m[2] - z) < 0.0004
    assert abs(moved.height_above_floor_m - h) < 0.0004
    # the on-top pixels are still told by the regularised map: the footprint is the same
    assert np.allclose(moved.footprint_m, low.footprint_m, atol=0.0006)


def test_too_few_unary_winners_near_the_top_leave_it_alone(rig, floor_plane):
    img, disp, masks = synthetic_scene([((0, 0, 200), (0.0, 0.0), 0.0318, 0.0158, 0.3, 0.0096)])
    mask = masks == 1
    pulled = np.where(mask, disp - 0.4, disp).astype(np.float32)
    far = np.where(mask, disp + 4.0, np.nan).astype(np.float32)  # every winner off the plane
    cfg = PerceptionConfig()
    a = measure_brick(mask, pulled, rig, floor_plane, cfg, None)
    b = measure_brick(mask, pulled, rig, floor_plane, cfg, None, unary=far)
    assert np.allclose(a.centre_cam_m, b.centre_cam_m) and a.height_above_floor_m == b.height_above_floor_m
