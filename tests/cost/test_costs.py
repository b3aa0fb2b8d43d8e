"""Classical costs: hand-computed values, borders, exact recovery of a known shift."""

from __future__ import annotations

import numpy as np
import pytest

from rapnet.cost import census_transform, compute_cost, list_costs
from rapnet.errors import ConfigError, ShapeError, ValueRangeError

L3x4 = np.array([[1, 2, 3, 4], [5, 6, 7, 8], [9, 10, 11, 12]], np.float32)
R3x4 = np.array([[2, 3, 4, 5], [6, 7, 8, 9], [10, 11, 12, 20]], np.float32)


def test_sad_1x1_by_hand():
    cv = compute_cost("sad", L3x4, R3x4, 0, 2, window=1)
    assert cv.shape == (3, 4, 2) and cv.d_min == 0
    # d = 0: |L - R| per pixel
    np.testing.assert_array_equal(cv.cost[:, :, 0], [[1, 1, 1, 1], [1, 1, 1, 1], [1, 1, 1, 8]])
    # d = 1: |L(x) - R(x-1)| (R is L + 1 shifted), first column outside the right image
    np.testing.assert_array_equal(cv.cost[:, :, 1], [[np.inf, 0, 0, 0], [np.inf, 0, 0, 0], [np.inf, 0, 0, 0]])
    cv = compute_cost("sad", L3x4, R3x4, 1, 2, window=1)
    assert cv.d_min == 1 and cv.cost[2, 3, 0] == 0 and np.isinf(cv.cost[1, 0, 0])


def test_ssd_and_sad_3x3_by_hand_with_replicated_border():
    # d = 0 per-pixel |diff| is 1 everywhere except 8 at (2, 3); squared: 64
    sad = compute_cost("sad", L3x4, R3x4, 0, 1, window=3).cost[:, :, 0]
    ssd = compute_cost("ssd", L3x4, R3x4, 0, 1, window=3).cost[:, :, 0]
    # pixel (1, 1): window rows 0..2, cols 0..2 -> nine ones
    assert sad[1, 1] == 9 and ssd[1, 1] == 9
    # pixel (2, 3): rows 1,2,2(replicated) x cols 2,3,3 -> the 8 appears 4 times
    assert sad[2, 3] == 5 * 1 + 4 * 8
    assert ssd[2, 3] == 5 * 1 + 4 * 64
    # pixel (0, 0) in the corner: all ones
    assert sad[0, 0] == 9


def test_zsad_lssad_ncc_by_hand_1x1_window():
    # with a 1x1 window the local mean is the pixel itself: ZSAD is 0 wherever defined
    z = compute_cost("zsad", L3x4, R3x4, 0, 2, window=1).cost
    assert np.all(z[np.isfinite(z)] == 0)
    # LSSAD 1x1: |L - (L/R) R| = 0
    ls = compute_cost("lssad", L3x4, R3x4, 0, 1, window=1).cost
    assert np.allclose(ls, 0, atol=1e-4)
    # NCC 1x1 of positive values is 1 -> cost 0
    n = compute_cost("ncc", L3x4, R3x4, 0, 1, window=1).cost
    assert np.allclose(n, 0, atol=1e-6)


def test_ncc_3x1_by_hand():
    left = np.array([[1, 2, 3]], np.float32)
    right = np.array([[2, 1, 1]], np.float32)
    c = compute_cost("ncc", left, right, 0, 1, window=(1, 3)).cost[0, 1, 0]
    expected = 1 - (1 * 2 + 2 * 1 + 3 * 1) / np.sqrt((1 + 4 + 9) * (4 + 1 + 1))
    assert c == pytest.approx(expected, rel=1e-5)


def test_lssad_ignores_a_gain_between_views():
    rng = np.random.default_rng(0)
    img = rng.uniform(20, 200, (12, 30)).astype(np.float32)
    cv = compute_cost("lssad", img, 0.5 * img, 0, 3, window=3).cost
    assert np.allclose(cv[:, :, 0], 0, atol=1e-3)
    assert (np.argmin(cv, axis=2)[:, 3:] == 0).all()


def test_census_transform_bits_by_hand():
    img = np.array([[5, 1, 9], [2, 4, 7], [4, 3, 8]], np.float32)
    bits = census_transform(img, 3)
    assert bits.shape == (3, 3, 1)
    # centre 4: neighbours in row-major order 5 1 9 2 | 7 4 3 8 -> darker: 1, 2, 3
    expected = (1 << 1) | (1 << 3) | (1 << 6)
    assert int(bits[1, 1, 0]) == expected


def test_census_hamming_by_hand():
    left = np.array([[0, 10, 0, 10]], np.float32)
    right = np.array([[10, 0, 10, 0]], np.float32)
    # (1, 3) window: 2 bits per pixel (left neighbour darker, right neighbour darker)
    cv = compute_cost("census", left, right, 0, 2, window=(1, 3)).cost
    # d=1 aligns left x with right x-1; right x=0 sees its replicated edge (not darker)
    assert cv[0, 0, 1] == np.inf
    assert cv[0, 1, 1] == 1 and cv[0, 2, 1] == 0 and cv[0, 3, 1] == 1
    # d=0: opposite patterns in the interior -> both bits differ
    assert cv[0, 1, 0] == 2 and cv[0, 2, 0] == 2


@pytest.mark.parametrize("name", ["sad", "ssd", "zsad", "lssad", "ncc", "census"])
@pytest.mark.parametrize("colour", [False, True])
def test_known_shift_comes_back_exactly(name, colour):
    rng = np.random.default_rng(7)
    shape = (24, 60, 3) if colour else (24, 60)
    wide = rng.integers(0, 256, (shape[0], shape[1] + 8) + shape[2:], dtype=np.uint8)
    d_true = 5
    left, right = wide[:, :60], wide[:, d_true:d_true + 60]  # right(x - 5) == left(x)
    cv = compute_cost(name, left, right, 0, 12)
    idx = np.argmin(cv.cost, axis=2)
    # every pixel whose windows lie inside both images (the default windows are <= 7 wide)
    assert (idx[3:-3, 12:56] == d_true).all()
    assert cv.cost[3:-3, 12:56, d_true].max() == pytest.approx(0.0, abs=1e-3)


def test_negative_disparities_and_inf_on_the_right():
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (6, 20), dtype=np.uint8)
    cv = compute_cost("sad", img, img, -2, 1, window=1)
    assert cv.d_min == -2
    assert np.isinf(cv.cost[:, -2:, 0]).all() and np.isinf(cv.cost[:, -1:, 1]).all()
    assert (cv.cost[:, :, 2] == 0).all()


def test_census_multiword_window():
    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, (10, 30), dtype=np.uint8)
    assert census_transform(img, 9).shape == (10, 30, 2)  # 80 bits -> two words
    cv = compute_cost("census", img, img, 0, 4, window=9)
    assert (cv.cost[:, :, 0] == 0).all()


def test_every_builtin_is_registered():
    assert {"sad", "ssd", "zsad", "lssad", "ncc", "census"} <= set(list_costs())


def test_bad_inputs():
    a = np.zeros((5, 8), np.uint8)
    with pytest.raises(ShapeError, match="same size"):
        compute_cost("sad", a, np.zeros((5, 9), np.uint8), 0, 2)
    with pytest.raises(ValueRangeError, match="does not fit an image 8 pixels wide"):
        compute_cost("sad", a, a, 0, 9)
    with pytest.raises(ValueRangeError, match="empty"):
        compute_cost("sad", a, a, 3, 3)
    nan = np.zeros((5, 8), np.float32)
    nan[2, 2] = np.nan
    with pytest.raises(ValueRangeError, match="NaN"):
        compute_cost("sad", nan, nan, 0, 2)
    with pytest.raises(ValueRangeError, match="odd"):
        compute_cost("sad", a, a, 0, 2, window=4)
    with pytest.raises(ConfigError, match="no parameter"):
        compute_cost("sad", a, a, 0, 2, windw=3)
    with pytest.raises(ConfigError, match="unknown cost 'nope'; known costs: .*census"):
        compute_cost("nope", a, a, 0, 2)


@pytest.mark.parametrize("window", [(3, 5), 9])
def test_census_transform_matches_a_plain_reference(window):
    rng = np.random.default_rng(11)
    img = rng.integers(0, 256, (7, 11)).astype(np.float32)
    wh, ww = (window, window) if isinstance(window, int) else window
    got = census_transform(img, window)
    for y in range(7):
        for x in range(11):
            bits, k = 0, 0
            for dy in range(-(wh // 2), wh // 2 + 1):
                for dx in range(-(ww // 2), ww // 2 + 1):
                    if dy == 0 and dx == 0:
                        continue
                    yy, xx = min(max(y + dy, 0), 6), min(max(x + dx, 0), 10)
                    bits |= int(img[yy, xx] < img[y, x]) << k
                    k += 1
            words = [int(w) for w in got[y, x]]
            assert sum(w << (64 * i) for i, w in enumerate(words)) == bits


@pytest.mark.parametrize("ndisp", [160, 256])
def test_census_aggregation_over_more_disparities_than_one_opencv_call(ndisp):
    # OpenCV 5 filters at most 128 channels at once: the aggregated volume must still equal
    # the per-plane box sums of the raw Hamming volume (inf where x - d leaves the image)
    rng = np.random.default_rng(ndisp)
    left, right = rng.integers(0, 256, (2, 9, ndisp + 12), dtype=np.uint8)
    raw = compute_cost("census", left, right, 0, ndisp, window=3).cost
    agg = compute_cost("census", left, right, 0, ndisp, window=3, aggregate=3).cost
    assert agg.shape == raw.shape == (9, ndisp + 12, ndisp)
    finite = np.where(np.isinf(raw), 0, raw)
    padded = np.pad(finite, ((1, 1), (1, 1), (0, 0)), mode="edge")
    want = sum(padded[dy:dy + 9, dx:dx + ndisp + 12] for dy in range(3) for dx in range(3))
    want[np.isinf(raw)] = np.inf
    np.testing.assert_array_equal(agg, want)
