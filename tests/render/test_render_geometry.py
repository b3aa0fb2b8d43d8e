"""Geometry of the renderer: metric depth of known planes, disparity warps, occlusion."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from rapnet.render.config import load_scene_config
from rapnet.render.groundtruth import nonoccluded, warp_check
from rapnet.render.renderer import StereoRenderer
from rapnet.render.rig import RenderRig
from rapnet.render.sample import render_sample, sample_rng
from rapnet.render.scene import SceneBuilder

RIG = RenderRig(160, 120, 80.0 / np.tan(np.radians(35.0)), 0.06)


@pytest.fixture(scope="module")
def renderer():
    r = StereoRenderer(RIG.width, RIG.height)
    yield r
    r.close()


def _plane_scene(normal_cam, dist):
    """A big box face with normal ``normal_cam`` (camera frame) at distance ``dist``."""
    b = SceneBuilder(sample_rng(0, 0), RIG, tex_size=64)
    b.set_camera(np.eye(4))  # world = left camera frame (OpenCV)
    n = np.asarray(normal_cam, float)
    n /= np.linalg.norm(n)
    from rapnet.render.rig import rotation_to_quat

    z = -n  # box local z points back at the camera
    x = np.cross([0, 1, 0], z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    inst = b.add_instance("plane", (0, 0, 0), rotation_to_quat(R))
    h = 0.01
    b.add_geom(inst, "box", (20, 20, h), b.material(b.texture("noise", cube=False)), pos=(0, 0, dist + h))
    b.add_light((0, -1, 0), (0, 1, 1), 0.8, 0.2, True, False, ambient=0.3)
    return b


@pytest.mark.parametrize("normal,dist", [((0, 0, -1), 0.5), ((0.3, -0.2, -1), 0.8), ((0, 0.6, -1), 1.7)])
def test_plane_depth_exact_to_0p1_mm(renderer, normal, dist):
    b = _plane_scene(normal, dist)
    model, data, _ = b.compile()
    views = renderer.render(model, data, segmentation=False)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    # plane: n.X = -dist with X = z * K^-1 [u, v, 1]
    v, u = np.mgrid[0:RIG.height, 0:RIG.width].astype(float)
    rays = np.stack([(u - (RIG.width - 1) / 2) / RIG.focal_px, (v - (RIG.height - 1) / 2) / RIG.focal_px,
                     np.ones_like(u)], axis=-1)
    z_true = -dist / (rays @ n)
    err = np.abs(views.left_depth - z_true)
    assert np.isfinite(views.left_depth).all()
    assert err.max() < 1e-4, f"max depth error {err.max() * 1000:.4f} mm"


def test_fronto_parallel_plane_has_constant_disparity(renderer):
    b = _plane_scene((0, 0, -1), 0.6)
    model, data, _ = b.compile()
    views = renderer.render(model, data, segmentation=False)
    d = RIG.focal_px * RIG.baseline_m / views.right_depth
    assert np.allclose(d, RIG.focal_px * RIG.baseline_m / 0.6, atol=1e-3)


@pytest.mark.parametrize("family", ["bin", "flying", "rooms"])
def test_warp_check_on_rendered_pairs(renderer, family):
    cfg = load_scene_config(family)
    for index in range(2):
        s = render_sample(RIG, family, cfg, 7, index, renderer)
        for key in ("warp_check_clean_nonocc",):
            wc = s.meta[key]
            assert wc["n_valid"] > 0.3 * RIG.width * RIG.height
            assert wc["mae_gt"] < 0.5 * wc["mae_zero"], wc
            assert wc["mae_gt"] < wc["control"]["plus1px"], wc
        assert s.gt.dtype == np.float32 and s.gt.shape == (RIG.height, RIG.width)
        fin = np.isfinite(s.gt)
        assert (s.gt[fin] > 0).all()
        assert not (s.nonocc & ~fin).any()


def test_nonoccluded_marks_occluded_strip():
    # background d=2 everywhere, a near square d=6 at columns 10..19 in the left view
    h, w = 4, 40
    dl = np.full((h, w), 2.0, np.float32)
    dl[:, 10:20] = 6.0
    dr = np.full((h, w), 2.0, np.float32)
    dr[:, 4:14] = 6.0  # the square seen by the right camera (x_r = x_l - 6)
    m = nonoccluded(dl, dr)
    assert not m[:, :2].any()  # x - d < 0: outside the right image
    assert m[:, 10:20].all()  # the near square is visible in both
    # background left of the square: x in [20, 24) maps to x_r in [18, 22): visible
    assert m[:, 20:24].all()
    # background at x in [8, 10) maps to x_r 6..8, hidden behind the square in the right view
    assert not m[:, 8:10].any()


def test_warp_check_recovers_a_known_shift():
    rng = np.random.default_rng(0)
    right = rng.uniform(0, 255, (20, 60)).astype(np.float32)
    left = np.zeros_like(right)
    left[:, 5:] = right[:, :-5]  # x_right = x_left - 5
    d = np.full(right.shape, 5.0, np.float32)
    d[:, :5] = np.inf
    wc = warp_check(left, right, d)
    assert wc["mae_gt"] < 1e-4 and wc["mae_zero"] > 10 and wc["control"]["plus1px"] > 10


@pytest.mark.parametrize("family", ["flying", "rooms"])
def test_scenes_are_lit(renderer, family):
    # MuJoCo's directional-light shadows once blackened whole rooms: every view must be lit
    cfg = load_scene_config(family)
    for index in range(6):
        s = render_sample(RIG, family, cfg, 21, index, renderer)
        assert max(s.meta["clean_mean_rgb"]) > 8, (index, s.meta["lights"])


def test_unacceptable_draws_are_redrawn_then_flagged(renderer):
    from rapnet.render.config import AcceptConfig, FlyingConfig

    ok = render_sample(RIG, "flying", FlyingConfig(), 3, 0, renderer)
    assert ok.meta["accepted"] and np.nanpercentile(np.where(np.isfinite(ok.gt), ok.gt, np.nan), 99.5) <= 0.4 * RIG.width
    never = FlyingConfig(accept=AcceptConfig(max_disparity_frac=0.001, tries=2))
    s = render_sample(RIG, "flying", never, 3, 0, renderer)
    assert not s.meta["accepted"] and len(s.meta["rejected_draws"]) == 2
    assert "disparity" in s.meta["rejected_draws"][0]


def test_supersampled_colour_keeps_depth_and_smooths_edges(renderer):
    b = SceneBuilder(sample_rng(0, 0), RIG, tex_size=64)
    b.set_camera(np.eye(4))
    inst = b.add_instance("board", (0, 0, 0))
    b.add_geom(inst, "box", (0.2, 0.2, 0.01), b.material(None, rgba=(0.9, 0.9, 0.9, 1), specular=0.0),
               pos=(0.01, 0.005, 0.8), quat=(0.995, 0.0, 0.0, 0.0998))  # oblique silhouette on black
    b.add_light((0, 0, 0), (0, 0, 1), 0.0, 0.0, True, False, ambient=1.0)
    model, data, _ = b.compile()
    v1 = renderer.render(model, data, segmentation=False, supersample=1)
    v2 = renderer.render(model, data, segmentation=False, supersample=2)
    np.testing.assert_array_equal(v1.left_depth, v2.left_depth)
    g1, g2 = v1.left_rgb.astype(float).mean(axis=2), v2.left_rgb.astype(float).mean(axis=2)
    top = g1.max()
    assert abs(g1.mean() - g2.mean()) < 0.02 * top  # the same picture on average
    between = lambda g: int(((g > 0.1 * top) & (g < 0.9 * top)).sum())
    assert between(g1) == 0  # no antialiasing: each pixel is board or background
    assert between(g2) > 100  # mixed pixels all along the silhouette


def test_masks_and_poses_agree_with_depth(renderer):
    from rapnet.render.rig import project

    cfg = load_scene_config("bin")
    s = render_sample(RIG, "bin", cfg, 5, 0, renderer)
    bricks = [o for o in s.objects if o["class"].startswith("brick") and o["pixels"] >= 15]
    assert len(bricks) >= 3
    for o in bricks:
        m = s.masks == o["id"]
        assert m.sum() == o["pixels"]
        z = np.median(s.depth[m])
        assert abs(z - o["t_cam_m"][2]) < 0.03, (o["class"], z, o["t_cam_m"])
        # the brick centre projects inside (or right next to) its mask
        u, v, _ = project(RIG, np.eye(4), np.array(o["t_cam_m"]))[0]
        ys, xs = np.nonzero(m)
        assert np.hypot(xs - u, ys - v).min() < 4.0
    assert set(np.unique(s.masks)) <= {0} | {o["id"] for o in s.objects}


def test_right_disparity_warps_left_onto_right(renderer):
    from rapnet.render.config import FlyingConfig
    from rapnet.render.sensor import SensorConfig

    clean = SensorConfig(exposure=(1, 1), camera_gain_spread=0, white_balance_spread=0, camera_wb_spread=0,
                         gamma=(1, 1), blur_p=0, noise_read=(0, 0), noise_shot=(0, 0), jpeg_p=0, supersample_p=0)
    s = render_sample(RIG, "flying", FlyingConfig(sensor=clean), 9, 0, renderer)
    # right pixel x sees left pixel x + d_R: sample the left view at x - (-d_R); the
    # right view's own non-occluded pixels come from the mirrored problem
    vis = np.fliplr(nonoccluded(np.fliplr(s.gt_right), np.fliplr(s.gt)))
    assert vis.mean() > 0.5
    wc = warp_check(s.right, s.left, -s.gt_right, vis)
    assert wc["mae_gt"] < 0.3 * wc["mae_zero"] and wc["mae_gt"] < wc["control"]["plus1px"]
    wrong = warp_check(s.right, s.left, s.gt_right, vis)  # the other sign is far worse
    assert wrong["mae_gt"] > 3 * wc["mae_gt"]
