import cv2
import numpy as np
import pytest

from rapnet.bench.suites import (
    EXPOSURES,
    ROBUSTNESS_SCENES,
    Plane,
    apply_exposure,
    make_suite,
    render_planes,
    robustness_suite,
)
from rapnet.errors import ConfigError


@pytest.fixture(scope="module")
def suite():
    return robustness_suite(seed=3, width=160, height=120, ndisp=32)


def _warp_right(right, gt):
    h, w = gt.shape
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    return cv2.remap(right, x - gt, y, cv2.INTER_CUBIC)


def test_scenes_and_determinism(suite):
    assert [s.name for s in suite] == list(ROBUSTNESS_SCENES)
    again = robustness_suite(seed=3, width=160, height=120, ndisp=32)
    for a, b in zip(suite, again):
        np.testing.assert_array_equal(a.left, b.left)
        np.testing.assert_array_equal(a.right, b.right)
        np.testing.assert_array_equal(a.gt, b.gt)
    other = robustness_suite(seed=4, width=160, height=120, ndisp=32)
    assert not np.array_equal(other[0].gt, suite[0].gt)
    for s in suite:
        assert s.left.dtype == np.uint8 and s.left.shape == (120, 160)
        assert s.dataset == "robustness" and s.ndisp == 32
        assert np.isfinite(s.gt).all() and 0 < s.gt.min() and s.gt.max() < 32
        assert 0.8 < s.nonocc.mean() < 1.0


@pytest.mark.parametrize("name", ["textured", "repeating", "weak-texture"])
def test_warping_right_with_gt_gives_left(suite, name):
    s = next(s for s in suite if s.name == name)
    left, right = s.meta["float_left"], s.meta["float_right"]
    # pixels whose horizontal neighbours are visible too (no interpolation across an edge)
    inner = cv2.erode(s.nonocc.astype(np.uint8), np.ones((1, 5), np.uint8)) > 0
    err = np.abs(_warp_right(right, s.gt) - left)[inner]
    scale = left.std()
    assert np.median(err) < 0.05 * scale and np.percentile(err, 99) < 0.12 * scale
    # the wrong disparity does not reproduce the left view
    bad = np.abs(_warp_right(right, s.gt + 3.0) - left)[inner]
    assert np.median(bad) > 5 * np.median(err)


def test_fronto_parallel_slab_matches_exactly(suite):
    s = suite[0]
    slab = float(s.meta["planes"][1]["c"])
    assert slab == int(slab)
    ys, xs = np.nonzero(s.nonocc & (s.gt == slab))
    assert ys.size > 100
    np.testing.assert_array_equal(s.meta["float_right"][ys, xs - int(slab)], s.meta["float_left"][ys, xs])


def test_occlusion_left_of_a_near_box():
    flat = np.full((10, 60), 1.0, np.float32)
    planes = [
        Plane(0.0, 0.0, 2.0, (-np.inf, -np.inf, np.inf, np.inf), flat, 20),
        Plane(0.0, 0.0, 8.0, (30, 0, 40, 9), flat, 20),
    ]
    _, _, gt, nonocc = render_planes(planes, 50, 10)
    assert (gt[:, 30:41] == 8).all() and (gt[:, :30] == 2).all()
    # background pixels 24..29 are hidden in the right view by the box (shift 8 vs 2)
    assert not nonocc[:, 24:30].any() and nonocc[:, 20:24].all() and nonocc[:, 30:].all()
    assert not nonocc[:, :2].any()  # they leave the right image


def test_exposure_scenes_are_the_textured_scene_relit(suite):
    base = suite[0]
    for s in suite:
        if s.name in EXPOSURES:
            np.testing.assert_array_equal(s.meta["float_left"], base.meta["float_left"])
            np.testing.assert_allclose(
                s.meta["float_right"], apply_exposure(base.meta["float_right"], **EXPOSURES[s.name]),
                atol=1e-4)
            assert not np.allclose(s.meta["float_right"], base.meta["float_right"], atol=5)


def test_apply_exposure_values():
    img = np.array([[0.0, 100.0, 255.0]], np.float32)
    np.testing.assert_allclose(apply_exposure(img, gain=2.0), [[0, 200, 255]])
    np.testing.assert_allclose(apply_exposure(img, offset=-50), [[0, 50, 205]])
    np.testing.assert_allclose(apply_exposure(img, gamma=2.0), [[0, 255 * (100 / 255) ** 2, 255]], rtol=1e-6)


def test_unknown_suite():
    with pytest.raises(ConfigError, match="unknown suite 'nope'.*robustness"):
        make_suite("nope")
