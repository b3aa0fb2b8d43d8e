"""The compiled map steps (LR check, hole filling) against their plain numpy definitions,
and the left-border rule on hand-made rows."""

from __future__ import annotations

import numpy as np
import pytest

from rapnet.errors import ValueRangeError
from rapnet.optim.refine import border_fill, fill_holes, lr_consistency


def _np_row_fill(disp, from_left):
    d = disp if from_left else disp[:, ::-1]
    W = d.shape[1]
    valid = np.isfinite(d)
    last = np.where(valid, np.arange(W)[None, :], -1)
    np.maximum.accumulate(last, axis=1, out=last)
    out = np.take_along_axis(np.where(valid, d, np.nan), np.maximum(last, 0), 1)
    out[last < 0] = np.nan
    return out if from_left else out[:, ::-1]


def _np_fill(disp, method):
    left, right = _np_row_fill(disp, True), _np_row_fill(disp, False)
    if method == "background":
        fill = np.fmin(left, right)
    else:
        W = disp.shape[1]
        x = np.arange(W, dtype=np.float64)[None, :]
        valid = np.isfinite(disp)
        li = np.maximum.accumulate(np.where(valid, x, -np.inf), axis=1)
        ri = np.minimum.accumulate(np.where(valid, x, np.inf)[:, ::-1], axis=1)[:, ::-1]
        use_left = (x - li) <= (ri - x)
        fill = np.where(use_left & np.isfinite(left), left, np.where(np.isfinite(right), right, left))
    out = disp.astype(np.float32, copy=True)
    holes = ~np.isfinite(out)
    out[holes] = fill[holes]
    return out


def _np_lr(disp, disp_right, max_diff):
    H, W = disp.shape
    out = disp.copy()
    valid = np.isfinite(disp)
    xr = np.rint(np.arange(W)[None, :] - np.where(valid, disp, 0.0)).astype(np.int64)
    inside = valid & (xr >= 0) & (xr < W)
    rows = np.broadcast_to(np.arange(H)[:, None], (H, W))
    dr = np.full((H, W), np.nan, np.float32)
    dr[inside] = disp_right[rows[inside], xr[inside]]
    with np.errstate(invalid="ignore"):
        bad = ~inside | ~(np.abs(disp - dr) <= max_diff)
    out[bad] = np.nan
    return out


def _holey(rng, shape, frac):
    d = (rng.random(shape) * 12).astype(np.float32)
    d[rng.random(shape) < frac] = np.nan
    return d


@pytest.mark.parametrize("frac", [0.0, 0.3, 0.9, 1.0])
@pytest.mark.parametrize("method", ["background", "nearest"])
def test_fill_equals_numpy_definition(method, frac, rng):
    d = _holey(rng, (7, 23), frac)
    np.testing.assert_array_equal(fill_holes(d, method), _np_fill(d, method))


@pytest.mark.parametrize("max_diff", [0.0, 0.5, 1.0, 2.5])
def test_lr_consistency_equals_numpy_definition(max_diff, rng):
    d = _holey(rng, (6, 30), 0.2)
    d[:, :3] += 20  # some matches fall outside the right image
    dr = np.round(_holey(rng, (6, 30), 0.2))
    np.testing.assert_array_equal(lr_consistency(d, dr, max_diff), _np_lr(d, dr, max_diff))


def test_border_fill_carries_the_interior_disparity():
    nan = np.nan
    # true disparity 6 everywhere: x = 0..5 cannot be matched (x - 6 < 0)
    row = np.array([[1, 2, 2, nan, 5, 6, 6, 6, 6, 6]], np.float32)
    out = border_fill(row, band=8)
    # 5 is within 1 px of 6: kept, and it becomes the reference further left
    np.testing.assert_array_equal(out, [[5, 5, 5, 5, 5, 6, 6, 6, 6, 6]])
    assert np.isnan(row[0, 3])  # input untouched


def test_border_fill_holes_take_the_right_neighbour_only_in_the_band():
    nan = np.nan
    row = np.array([[0, nan, 1, 1, 1, nan, 3, 3]], np.float32)  # x - d >= 0 with the neighbours' d
    np.testing.assert_array_equal(border_fill(row, band=3), [[0, 1, 1, 1, 1, nan, 3, 3]])
    np.testing.assert_array_equal(border_fill(row, band=0), row)


def test_border_fill_changes_nothing_where_the_match_is_inside():
    row = np.array([[0, 1, 1, 2, 2, 3, 3, 3]], np.float32)
    np.testing.assert_array_equal(border_fill(row, band=8), row)
    with pytest.raises(ValueRangeError, match="tolerance"):
        border_fill(row, 8, -1)
