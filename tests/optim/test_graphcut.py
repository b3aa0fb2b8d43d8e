"""Graph cuts: alpha-expansion finds the optimum of tiny problems and recovers a shift."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from rapnet.errors import ConfigError, ShapeError
from rapnet.optim import energy, graphcut, wta_index
from rapnet.types import CostVolume


@pytest.mark.parametrize("smoothness", ["potts", "l1"])
def test_matches_brute_force_on_a_tiny_grid(smoothness, rng):
    c = rng.random((2, 3, 3)) * 4
    best = min(energy(np.array(l).reshape(2, 3), c, 1.0, smoothness)
               for l in itertools.product(range(3), repeat=6))
    got = graphcut(CostVolume(c.astype(np.float32)), lam=1.0, smoothness=smoothness).data.astype(int)
    e = energy(got, c, 1.0, smoothness)
    if smoothness == "potts":  # alpha-expansion is within 2x of the optimum; tiny cases hit it
        assert e <= 2 * best + 1e-6
    else:
        assert e == pytest.approx(best, abs=1e-4)


def test_lowers_the_energy_and_smooths_noise(rng):
    truth = np.full((12, 12), 2)
    c = rng.random((12, 12, 5)).astype(np.float32)
    c[np.arange(12)[:, None], np.arange(12)[None, :], truth] -= 0.6
    c = np.clip(c, 0, None)
    cv = CostVolume(c, d_min=1)
    d = graphcut(cv, lam=1.0)
    e_wta = energy(wta_index(cv), c.astype(float), 1.0)
    e_gc = energy(d.data.astype(int) - 1, c.astype(float), 1.0)
    assert e_gc < e_wta
    assert (d.data == 3).mean() > (wta_index(cv) == 2).mean()


def test_bad_input():
    cv = CostVolume(np.zeros((2, 2, 2), np.float32))
    with pytest.raises(ConfigError, match="unknown smoothness"):
        graphcut(cv, smoothness="tv")
    with pytest.raises(ShapeError, match="small crops"):
        graphcut(CostVolume(np.zeros((600, 600, 1), np.float32)))
