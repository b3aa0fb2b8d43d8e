"""The tracker cost bench on a tiny shifted texture."""

from __future__ import annotations

import numpy as np

from rapnet.bench.tracking import shifted, tracker_cost


def test_shifted():
    a = np.arange(12, dtype=np.uint8).reshape(3, 4)
    assert shifted(a, 1, 0).tolist() == [[0, 0, 1, 2], [4, 4, 5, 6], [8, 8, 9, 10]]
    assert shifted(a, 0, 1)[1:].tolist() == a[:2].tolist()


def test_tracker_cost_follows_the_shift():
    rng = np.random.default_rng(0)
    img = np.repeat(rng.integers(0, 255, (120, 160, 1), np.uint8), 3, axis=2)
    r = tracker_cost(img, [(40, 40, 24, 20), (90, 60, 20, 20)], "kcf", frames=5)
    assert r["boxes"] == 2 and r["success"] == 1.0 and r["ms_per_box_median"] > 0
    assert r["max_err_px"] <= 3.0
