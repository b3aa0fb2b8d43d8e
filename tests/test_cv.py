"""rapnet._cv: OpenCV calls on arrays with more channels than one OpenCV Mat holds."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from rapnet import _cv
from rapnet._cv import SAFE_MAX_CHANNELS, max_channels, per_channel


def _box(a):
    return cv2.boxFilter(a, cv2.CV_32F, (3, 5), normalize=False, borderType=cv2.BORDER_REPLICATE)


def test_limit_is_probed_accepted_and_safe_on_both_majors():
    n = max_channels()
    assert 4 <= n <= SAFE_MAX_CHANNELS == 128
    assert _box(np.zeros((2, 2, n), np.float32)).shape == (2, 2, n)


@pytest.mark.parametrize("channels", [1, 3, 128, 129, 160, 256, 300])
def test_box_filter_of_any_channel_count_equals_plane_by_plane(channels):
    vol = np.random.default_rng(channels).random((6, 7, channels), dtype=np.float32)
    got = per_channel(_box, vol)
    want = np.stack([_box(np.ascontiguousarray(vol[:, :, c])) for c in range(channels)], axis=2)
    np.testing.assert_array_equal(got.reshape(want.shape), want)
    if channels > 1:
        assert got.shape == vol.shape


@pytest.mark.parametrize("channels", [7, 14, 15, 22])
def test_slice_boundaries_with_a_small_limit(monkeypatch, channels):
    # a limit of 7 puts slice edges at 7, 14, 21: a last slice of one channel comes back (H, W)
    monkeypatch.setattr(_cv, "max_channels", lambda: 7)
    calls = []

    def blur(a, k):
        calls.append(a.shape[2] if a.ndim == 3 else 0)
        assert a.ndim == 2 or a.shape[2] <= 7 and a.flags.c_contiguous
        return cv2.blur(a, k)

    vol = np.random.default_rng(0).random((5, 9, channels), dtype=np.float32)
    got = per_channel(blur, vol, (3, 3))
    assert got.shape == vol.shape and sum(calls) == channels
    for c in range(channels):
        np.testing.assert_allclose(got[:, :, c], cv2.blur(np.ascontiguousarray(vol[:, :, c]), (3, 3)), rtol=1e-6)


def test_size_changing_calls_and_warps(monkeypatch):
    monkeypatch.setattr(_cv, "max_channels", lambda: 4)
    vol = np.random.default_rng(1).random((8, 10, 9), dtype=np.float32)
    small = per_channel(cv2.resize, vol, (5, 4), interpolation=cv2.INTER_AREA)
    assert small.shape == (4, 5, 9)
    np.testing.assert_allclose(small[:, :, 8], cv2.resize(np.ascontiguousarray(vol[:, :, 8]), (5, 4),
                                                          interpolation=cv2.INTER_AREA), rtol=1e-6)
    mx = (np.arange(10, dtype=np.float32)[None, :] - 2).repeat(8, 0)
    my = np.arange(8, dtype=np.float32)[:, None].repeat(10, 1)
    shifted = per_channel(cv2.remap, vol, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    np.testing.assert_array_equal(shifted[:, 2:], vol[:, :-2])


def test_plain_images_pass_through_unchanged():
    img = np.arange(20, dtype=np.float32).reshape(4, 5)
    np.testing.assert_array_equal(per_channel(_box, img), _box(img))
    assert per_channel(_box, img).ndim == 2
