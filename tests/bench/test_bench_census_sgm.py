"""The census-SGM timing harness runs on a tiny pair and reports every stage and method."""

from __future__ import annotations

import numpy as np

from rapnet.bench.census_sgm import stage_times, whole_runs


def test_stage_times_and_whole_runs_on_a_tiny_pair(rng):
    base = rng.integers(0, 256, (24, 70), dtype=np.uint8)
    left, right = base[:, :64], base[:, 4:68]
    stages = stage_times(left, right, 16, reps=1)
    assert len(stages) == 7 and all(np.isfinite(v) for v in stages.values())
    runs = whole_runs(left, right, 16, reps=1, presets=("census-sgm3",))
    assert set(runs) == {"opencv-sgbm", "census-sgm3"}
    assert all(r["wall_min"] > 0 and r["wall_median"] >= r["wall_min"] for r in runs.values())
