"""SGM: the numba kernels against a plain-Python recurrence, a known minimum path, shapes."""

from __future__ import annotations

import numpy as np
import pytest

from rapnet.errors import ConfigError, ShapeError, ValueRangeError
from rapnet.optim import PATHS_4, PATHS_8, sgm, wta_index
from rapnet.optim._sgm_kernels import sgm_pass
from rapnet.types import CostVolume


def reference_path(C, dy, dx, p1, p2, guide=None, gamma=0.0):
    """L_r of one direction, written from the textbook formula with Python loops."""
    H, W, D = C.shape
    L = np.zeros_like(C, dtype=np.float64)
    ys = range(H) if dy >= 0 else range(H - 1, -1, -1)
    xs = list(range(W)) if dx >= 0 else list(range(W - 1, -1, -1))
    for y in ys:
        for x in xs:
            yp, xp = y - dy, x - dx
            if not (0 <= yp < H and 0 <= xp < W):
                L[y, x] = C[y, x]
                continue
            pen2 = p2
            if gamma > 0:
                pen2 = max(p1, p2 / (1 + abs(guide[y, x] - guide[yp, xp]) / gamma))
            prev = L[yp, xp]
            m = prev.min()
            for d in range(D):
                cands = [prev[d], m + pen2]
                if d > 0:
                    cands.append(prev[d - 1] + p1)
                if d < D - 1:
                    cands.append(prev[d + 1] + p1)
                L[y, x, d] = C[y, x, d] + min(cands) - m
    return L


SWEEPS = {  # (forward, eight) -> the directions one sweep computes
    (True, False): [(0, 1), (1, 0)],
    (False, False): [(0, -1), (-1, 0)],
    (True, True): [(0, 1), (1, 0), (1, 1), (1, -1)],
    (False, True): [(0, -1), (-1, 0), (-1, -1), (-1, 1)],
}


@pytest.mark.parametrize("sweep", list(SWEEPS))
def test_each_sweep_matches_reference(sweep, rng):
    C = rng.integers(0, 20, (6, 7, 5)).astype(np.int16)
    S = np.zeros_like(C)
    sgm_pass(C, S, np.zeros((1, 1), np.float32), sweep[0], sweep[1], np.int16(2), np.int16(9), np.float32(0))
    expected = sum(reference_path(C.astype(np.float64), dy, dx, 2, 9) for dy, dx in SWEEPS[sweep])
    np.testing.assert_array_equal(S, expected)


@pytest.mark.parametrize("paths", [4, 8])
def test_gradient_adapted_p2_matches_reference(paths, rng):
    C = rng.integers(0, 20, (6, 7, 5)).astype(np.float32)
    guide = rng.integers(0, 255, (6, 7)).astype(np.float32)
    out = sgm(CostVolume(C), p1=2, p2=9, paths=paths, p2_gamma=10.0, guide=guide)
    dirs = PATHS_4 if paths == 4 else PATHS_8
    expected = sum(reference_path(C, dy, dx, 2, 9, guide, 10.0) for dy, dx in dirs)
    # the int16 kernels round the adapted P2 to 1/scale (scale = 4000 // (19 + 9) = 142)
    np.testing.assert_allclose(out.cost, expected, atol=0.05 * paths)
    plain = sgm(CostVolume(C), p1=2, p2=9, paths=paths).cost
    assert np.abs(out.cost - plain).max() > 0.5  # the adaptation is in effect


def test_float_costs_are_quantised_finely(rng):
    C = rng.random((5, 6, 4)).astype(np.float32)
    out = sgm(CostVolume(C), p1=0.1, p2=0.4, paths=8).cost
    expected = sum(reference_path(C, dy, dx, 0.1, 0.4) for dy, dx in PATHS_8)
    np.testing.assert_allclose(out, expected, atol=8 * 2e-3)


@pytest.mark.parametrize("paths", [4, 8])
def test_sum_of_paths_and_shape(paths, rng):
    C = rng.integers(0, 10, (5, 6, 4)).astype(np.float32)
    out = sgm(CostVolume(C, d_min=3), p1=1, p2=4, paths=paths)
    assert out.shape == C.shape and out.d_min == 3 and out.cost.dtype == np.float32
    expected = sum(reference_path(C, dy, dx, 1, 4) for dy, dx in (PATHS_4 if paths == 4 else PATHS_8))
    np.testing.assert_allclose(out.cost, expected, rtol=1e-6)


def test_known_minimum_path_wins_over_noisy_winners():
    # one row; the true disparities step by one; decoys of cost 0 at isolated pixels
    truth = np.array([1, 1, 1, 2, 2, 2, 2, 3, 3, 3])
    D = 6
    C = np.ones((1, truth.size, D), np.float32)
    C[0, np.arange(truth.size), truth] = 0.2
    decoys = {2: 5, 5: 0, 8: 5}
    for x, d in decoys.items():
        C[0, x, d] = 0.0
    assert (wta_index(CostVolume(C))[0, list(decoys)] == list(decoys.values())).all()
    out = sgm(CostVolume(C), p1=0.1, p2=2.0, paths=4)
    np.testing.assert_array_equal(wta_index(out)[0], truth)


def test_infinite_costs_stay_infinite_and_do_not_poison(rng):
    C = rng.random((4, 8, 5)).astype(np.float32)
    C[:, :3, 4] = np.inf
    out = sgm(CostVolume(C), p1=0.5, p2=2, paths=8)
    assert np.isinf(out.cost[:, :3, 4]).all()
    assert np.isfinite(out.cost[:, 3:]).all() and np.isfinite(out.cost[:, :, :4]).all()


def test_libsgm_backend_runs_when_installed(rng):
    pytest.importorskip("c_libsgm")
    C = rng.random((6, 7, 5)).astype(np.float32)
    out = sgm(CostVolume(C), p1=0.5, p2=2, paths=8, backend="libsgm")
    assert out.shape == C.shape and np.isfinite(out.cost).all()


def test_bad_parameters():
    cv = CostVolume(np.zeros((3, 4, 2), np.float32))
    with pytest.raises(ConfigError, match="paths must be 4 or 8, got 6"):
        sgm(cv, paths=6)
    with pytest.raises(ValueRangeError, match="P1 <= P2"):
        sgm(cv, p1=5, p2=1)
    with pytest.raises(ConfigError, match="needs a guide"):
        sgm(cv, p2_gamma=5.0)
    with pytest.raises(ShapeError, match="guide must be"):
        sgm(cv, p2_gamma=5.0, guide=np.zeros((2, 2)))
    with pytest.raises(ConfigError, match="unknown SGM backend"):
        sgm(cv, backend="cuda")
