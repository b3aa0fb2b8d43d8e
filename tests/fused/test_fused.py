"""rapnet.fused decides, in one place, which chains take a fused path."""

from __future__ import annotations

import numpy as np

from rapnet.cost import register_cost
from rapnet.cost.census import census
from rapnet.fused import census_sgm_applies, sgm_winners_applies
from rapnet.stereo import StereoMatcher


def _cfg(preset, **overrides):
    return StereoMatcher.from_preset(preset, **overrides).config


def test_sgm_winners_applies_only_to_equal_chains():
    ok = [[], [{"name": "subpixel"}], [{"name": "subpixel"}, {"name": "lr_check"}, {"name": "median"}]]
    bad = [[{"name": "uniqueness"}], [{"name": "lr_check"}, {"name": "subpixel"}]]
    for refine in ok:
        assert sgm_winners_applies(_cfg("census-sgm", refine=refine)), refine
        assert not sgm_winners_applies(_cfg("census-sgm", refine=refine), fast=False), refine
    for refine in bad:
        assert not sgm_winners_applies(_cfg("census-sgm", refine=refine)), refine
    assert not sgm_winners_applies(_cfg("sad"))
    assert not sgm_winners_applies(_cfg("luo-onnx-wta"))


def test_census_sgm_applies_to_plain_census_sgm_on_numba():
    assert census_sgm_applies(_cfg("census-sgm")) and census_sgm_applies(_cfg("census-sgm3"))
    assert not census_sgm_applies(_cfg("census-sgm"), fast=False)
    assert not census_sgm_applies(_cfg("census-wta"))  # WTA
    assert not census_sgm_applies(_cfg("census-sgm", cost={"aggregate": 3}))
    assert not census_sgm_applies(_cfg("census-sgm", refine=[{"name": "uniqueness"}]))
    assert not census_sgm_applies(_cfg("luo-onnx-sgm"))


def test_census_sgm_applies_only_to_the_built_in_census():
    def other(left, right, d_min, d_max, window=7, aggregate=1):
        return census(left, right, d_min, d_max, window=window)

    register_cost("census", other, overwrite=True)
    try:
        assert not census_sgm_applies(_cfg("census-sgm"))
    finally:
        register_cost("census", census, overwrite=True)
    assert census_sgm_applies(_cfg("census-sgm"))


def test_compute_takes_the_fused_path_when_census_sgm_applies(monkeypatch, rng):
    import rapnet.stereo as stereo

    calls = []
    real = stereo.census_sgm_winners
    monkeypatch.setattr(stereo, "census_sgm_winners", lambda *a, **k: calls.append(1) or real(*a, **k))
    base = rng.integers(0, 256, (24, 70), dtype=np.uint8)
    left, right = base[:, :64], base[:, 4:68]
    cfg = _cfg("census-sgm")
    assert np.nanmedian(StereoMatcher(cfg).compute(left, right, 0, 16).data) == 4.0
    assert calls == [1]
    StereoMatcher(cfg, fast=False).compute(left, right, 0, 16)
    StereoMatcher.from_preset("census-wta").compute(left, right, 0, 16)
    assert calls == [1]


def test_optim_imports_nothing_from_cost():
    """The fused kernel lives in rapnet.fused: rapnet.optim stands on its own."""
    import subprocess
    import sys
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    code = ("import sys, rapnet.optim, rapnet.optim.sgm, rapnet.optim.graphcut\n"
            "print(sorted(m for m in sys.modules if m.split('.')[:2] in (['rapnet', 'cost'], ['rapnet', 'stereo'],"
            " ['rapnet', 'bench'], ['rapnet', 'fused'])))")
    r = subprocess.run([sys.executable, "-c", code], cwd=repo, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-800:]
    assert r.stdout.strip() == "[]", r.stdout
