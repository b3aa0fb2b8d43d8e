"""sgm_winners: the fused SGM + winners equals sgm -> winners -> subpixel on the float volume."""

from __future__ import annotations

import numpy as np
import pytest

from rapnet.errors import ConfigError, ShapeError, ValueRangeError
from rapnet.optim import sgm, subpixel, winners
from rapnet.optim.sgm import sgm_winners
from rapnet.types import CostVolume


def _volume(seed: int, H: int = 18, W: int = 40, D: int = 11, d_min: int = 3) -> CostVolume:
    rng = np.random.default_rng(seed)
    c = (rng.random((H, W, D)) * 10).astype(np.float32)
    x, d = np.arange(W)[:, None], np.arange(d_min, d_min + D)[None]
    c[:, x - d < -2] = np.inf   # the column rule of a region volume (x - d may leave the crop)
    c[4, 5, 6] = c[7, 30, 0] = np.inf  # and scattered samples
    return CostVolume(c, d_min)


@pytest.mark.parametrize("paths", [4, 8])
@pytest.mark.parametrize("method", [None, "parabola", "equiangular"])
def test_equals_the_general_chain(paths, method):
    cv = _volume(paths)
    S = sgm(cv, 1.5, 6.0, paths)
    left, right = winners(S)
    ref = subpixel(S, left, method) if method else np.where(left < 0, np.nan, left + cv.d_min).astype(np.float32)
    got, got_right = sgm_winners(cv, 1.5, 6.0, paths, subpixel=method, want_right=True)
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    assert np.nanmax(np.abs(got - ref)) < 1e-5
    assert np.array_equal(got_right, right)
    only_left, none = sgm_winners(cv, 1.5, 6.0, paths, subpixel=method)
    assert none is None and np.array_equal(only_left, got, equal_nan=True)


def test_all_inf_pixel_is_nan_and_guide_is_used():
    cv = _volume(1)
    cv.cost[2, 3] = np.inf
    guide = np.random.default_rng(2).random(cv.shape[:2]).astype(np.float32) * 50
    S = sgm(cv, 1.0, 8.0, 4, p2_gamma=5.0, guide=guide)
    l, _ = winners(S)
    ref = subpixel(S, l)
    got, _ = sgm_winners(cv, 1.0, 8.0, 4, p2_gamma=5.0, guide=guide)
    assert np.isnan(got[2, 3]) and np.array_equal(np.isnan(got), np.isnan(ref))
    assert np.nanmax(np.abs(got - ref)) < 1e-5


def test_bad_arguments():
    cv = _volume(0)
    with pytest.raises(ConfigError, match="paths must be 4 or 8"):
        sgm_winners(cv, 1, 2, paths=3)
    with pytest.raises(ConfigError, match="unknown subpixel"):
        sgm_winners(cv, 1, 2, subpixel="cubic")
    with pytest.raises(ShapeError, match="guide"):
        sgm_winners(cv, 1, 2, p2_gamma=3.0, guide=np.zeros((2, 2), np.float32))


def test_right_view_left_of_the_volume():
    """right_lo < 0: right pixels left of the first column, their candidates inside the volume."""
    cv = _volume(3)
    S = sgm(cv, 1.5, 6.0, 4)
    _, right = winners(S)
    _, wide = sgm_winners(cv, 1.5, 6.0, 4, want_right=True, right_lo=-5)
    assert wide.shape == (cv.shape[0], cv.shape[1] + 5)
    assert np.array_equal(wide[:, 5:], right)
    H, W, D = cv.shape
    for y in range(H):
        for xr in range(-5, 0):
            vals = [(S.cost[y, xr + cv.d_min + i, i], i) for i in range(D) if 0 <= xr + cv.d_min + i < W]
            vals = [(v, i) for v, i in vals if np.isfinite(v)]
            assert wide[y, xr + 5] == (min(vals)[1] if vals else -1)
    with pytest.raises(ValueRangeError, match="right_lo"):
        sgm_winners(cv, 1, 2, right_lo=1)


def test_known_cap_and_ranges_give_the_same_result():
    from rapnet.optim._sgm_kernels import finite_max

    rng = np.random.default_rng(4)
    H, W, D, d_min = 14, 30, 9, 2
    c = (rng.random((H, W, D)) * 7).astype(np.float32)
    i = np.arange(D)[None]
    lo, hi = np.maximum(0, 5 - np.arange(W)), np.full(W, D)
    hi[-3:] = D - 2
    finite = (i >= lo[:, None]) & (i < hi[:, None])
    c[:, ~finite] = np.inf
    cv = CostVolume(c, d_min)
    ref = sgm_winners(cv, 1.0, 5.0, 4, want_right=True, right_lo=-3)
    got = sgm_winners(cv, 1.0, 5.0, 4, want_right=True, right_lo=-3, cap=float(finite_max(c)), ranges=(lo, hi))
    assert np.array_equal(ref[0], got[0], equal_nan=True) and np.array_equal(ref[1], got[1])
    with pytest.raises(ShapeError, match="ranges"):
        sgm_winners(cv, 1.0, 5.0, 4, ranges=(lo[:-1], hi))
