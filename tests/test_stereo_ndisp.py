"""Every stereo preset and the OpenCV peers over 160 and 256 disparities.

OpenCV 5 holds at most 128 channels in one call (OpenCV 4: 512); a cost volume wider
than that must still go through every step. A random texture shifted by a known
disparity must come back.
"""

from __future__ import annotations

import numpy as np
import pytest

from rapnet.bench.peers import get_method
from rapnet.stereo import StereoMatcher, list_presets

SHIFT = 7
HEIGHT, WIDTH = 40, 300


def _pair(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Left/right views of one texture, right = left shifted SHIFT px (x_right = x_left - d)."""
    wide = np.random.default_rng(seed).integers(0, 256, (HEIGHT, WIDTH + SHIFT), dtype=np.uint8)
    return wide[:, :WIDTH], wide[:, SHIFT:SHIFT + WIDTH]


def _learned(name: str) -> bool:
    return name.startswith("luo")


@pytest.mark.parametrize("ndisp", [160, 256])
@pytest.mark.parametrize("name", list_presets())
def test_every_preset_matches_a_known_shift_over_many_disparities(name, ndisp):
    left, right = _pair()
    d = StereoMatcher.from_preset(name).compute(left, right, 0, ndisp).data
    assert d.shape == left.shape and d.dtype == np.float32
    assert not np.isinf(d).any()
    inner = d[5:-5, 16:-5]
    assert np.isfinite(inner).mean() > 0.9
    # learned costs are only asked for a mostly right map; classical ones for nearly all pixels
    assert np.nanmean(np.abs(inner - SHIFT) < 0.5) > (0.8 if _learned(name) else 0.95)


@pytest.mark.parametrize("ndisp", [160, 256])
@pytest.mark.parametrize("peer", ["opencv-bm", "opencv-sgbm"])
def test_opencv_peers_over_many_disparities(peer, ndisp):
    left, right = _pair(1)
    d = get_method(peer)(left, right, ndisp).data
    assert d.shape == left.shape
    seen = d[5:-5, ndisp:-5]  # both leave the left ndisp columns empty
    assert np.isfinite(seen).mean() > 0.8
    assert np.nanmean(np.abs(seen - SHIFT) < 0.5) > 0.9
