"""The fused census + SGM + winners kernels equal the unfused reference exactly."""

from __future__ import annotations

import numpy as np
import pytest

from rapnet.cost.census import census_int16
from rapnet.errors import ConfigError
from rapnet.optim import index_to_disparity, lr_consistency
from rapnet.optim._sgm_kernels import sgm_pass, winners_q
from rapnet.fused import census_sgm_winners
from rapnet.optim.sgm import sgm_scale, sgm_winners_int16


def _pair(rng, h, w, colour, shift=3):
    shape = (h, w, 3) if colour else (h, w)
    left = rng.integers(0, 256, shape).astype(np.float32)
    right = np.roll(left, -shift, axis=1) + rng.normal(0, 6, shape).astype(np.float32)
    return left, right


def _reference(left, right, d_min, d_max, win, p1, p2, paths, gamma, guide, sub):
    channels = 1 if left.ndim == 2 else left.shape[2]
    scale = sgm_scale(channels * (win * win - 1), p2)
    q, _ = census_int16(left, right, d_min, d_max, win, int(scale))
    return sgm_winners_int16(q, d_min, scale, p1, p2, paths, gamma, guide, sub)


CASES = [  # (h, w, d_min, d_max, window, paths, p2_gamma, colour, subpixel)
    (9, 23, 0, 5, 7, 8, 0.0, False, "parabola"),
    (12, 40, 2, 22, 7, 8, 20.0, False, "parabola"),
    (11, 37, 0, 33, 7, 4, 20.0, True, "equiangular"),
    (10, 30, 0, 16, 5, 8, 10.0, True, None),
    (8, 50, 3, 40, 9, 4, 0.0, False, "parabola"),  # 9x9: two 64-bit words
    (1, 20, 0, 7, 3, 8, 5.0, False, "parabola"),  # one row: both sweeps meet at once
]


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("threads", [1, 2])
def test_fused_equals_reference(case, threads, rng):
    h, w, d_min, d_max, win, paths, gamma, colour, sub = case
    left, right = _pair(rng, h, w, colour)
    guide = left if left.ndim == 2 else left.mean(axis=2).astype(np.float32)
    p1, p2 = 8.0, 32.0
    d_ref, r_ref = _reference(left, right, d_min, d_max, win, p1, p2, paths, gamma, guide, sub)
    d, r = census_sgm_winners(left, right, d_min, d_max, win, p1, p2, paths, gamma, guide, sub, threads=threads)
    np.testing.assert_array_equal(d, d_ref)  # NaN where the reference has NaN, bit-equal elsewhere
    np.testing.assert_array_equal(r, r_ref)


def _three_path_reference(left, right, d_min, d_max, win, p1, p2, gamma, guide, sub):
    """Horizontal both ways + vertical from the top, from the plain kernels: the forward
    4-path sweep gives (0, 1) and (1, 0); (0, -1) is the forward sweep of each row alone,
    mirrored (a one-row image has no vertical path beyond its costs)."""
    scale = sgm_scale(win * win - 1, p2)
    q, _ = census_int16(left, right, d_min, d_max, win, int(scale))
    g = guide if gamma > 0 else np.zeros((1, 1), np.float32)
    a1, a2 = np.int16(round(p1 * scale)), np.int16(round(p2 * scale))
    A = np.empty_like(q)
    sgm_pass(q, A, g, True, False, a1, a2, np.float32(gamma))
    B = np.empty_like(q)
    for y in range(q.shape[0]):
        row = np.ascontiguousarray(q[y:y + 1, ::-1])
        grow = np.ascontiguousarray(g[y:y + 1, ::-1]) if gamma > 0 else g
        out = np.empty_like(row)
        sgm_pass(row, out, grow, True, False, a1, a2, np.float32(gamma))
        B[y] = (out[0, ::-1].astype(np.int32) - q[y]).astype(np.int16)
    method = {None: 0, "parabola": 1, "equiangular": 2}[sub]
    return winners_q(A, B, d_min, method, np.float32(scale))


@pytest.mark.parametrize("case", [c for c in CASES if not c[7]])  # grey: the preset's use
def test_three_paths_equal_reference(case, rng):
    h, w, d_min, d_max, win, _, gamma, _, sub = case
    left, right = _pair(rng, h, w, False)
    d_ref, r_ref = _three_path_reference(left, right, d_min, d_max, win, 8.0, 32.0, gamma, left, sub)
    d, r = census_sgm_winners(left, right, d_min, d_max, win, 8.0, 32.0, 3, gamma, left, sub, threads=1)
    np.testing.assert_array_equal(d, d_ref)
    np.testing.assert_array_equal(r, r_ref)


def test_three_paths_in_two_stripes(rng):
    from rapnet.fused import THREE_PATH_OVERLAP

    h = 4 * THREE_PATH_OVERLAP
    base = rng.integers(0, 256, (h, 90)).astype(np.float32)
    base = (base + np.roll(base, 1, 0) + np.roll(base, 1, 1)) / 3  # some texture at several scales
    left, right = base[:, :80], base[:, 5:85] + rng.normal(0, 3, (h, 80)).astype(np.float32)
    one, r1 = census_sgm_winners(left, right, 0, 16, 7, 8, 32, 3, 20.0, left, "parabola", threads=1)
    two, r2 = census_sgm_winners(left, right, 0, 16, 7, 8, 32, 3, 20.0, left, "parabola", threads=2)
    m = h // 2
    np.testing.assert_array_equal(two[:m], one[:m])  # the upper stripe is the single sweep
    np.testing.assert_array_equal(r2[:m], r1[:m])
    same = (np.isnan(one[m:]) & np.isnan(two[m:])) | (one[m:] == two[m:])
    assert same.mean() > 0.99  # the lower stripe's vertical paths have forgotten their start


@pytest.mark.parametrize("max_diff", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("paths", [3, 8])
def test_row_by_row_lr_check_equals_the_map_step(max_diff, paths, rng):
    left, right = _pair(rng, 12, 50, False, shift=4)
    right[:, 20:26] = rng.integers(0, 256, (12, 6))  # a patch the left view does not see
    d0, r0 = census_sgm_winners(left, right, 0, 20, 7, 8, 32, paths, 20.0, left, "parabola", threads=1)
    d1, r1 = census_sgm_winners(left, right, 0, 20, 7, 8, 32, paths, 20.0, left, "parabola", threads=1,
                                lr_check=max_diff)
    np.testing.assert_array_equal(r1, r0)
    expected = lr_consistency(d0, index_to_disparity(r0, 0), max_diff)
    np.testing.assert_array_equal(d1, expected)
    assert np.isnan(d1).sum() > np.isnan(d0).sum()  # the check removed something


def test_fused_recovers_a_shift(rng):
    left, right = _pair(rng, 20, 60, False, shift=5)
    d, _ = census_sgm_winners(left, right, 0, 16, 7, 8, 32, subpixel=None)
    assert np.mean(d[:, 20:-8] == 5) > 0.95


def test_fused_bad_paths(rng):
    left, right = _pair(rng, 5, 20, False)
    with pytest.raises(ConfigError, match="paths must be 3, 4 or 8"):
        census_sgm_winners(left, right, 0, 4, 7, 8, 32, paths=6)
