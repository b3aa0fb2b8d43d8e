import math

import pytest

from rapnet.calib.planner import depth_step, focal_from_hfov, format_plan, parse_range, plan_rig, plot_plan
from rapnet.errors import ValueRangeError


def test_plan_values():
    f, rows = plan_rig(90.0, 640, (0.25, 0.5), [0.05, 0.1], subpixel=0.25)
    assert f == pytest.approx(320.0)
    r = rows[1]
    assert r.d_max == pytest.approx(320 * 0.1 / 0.25) and r.d_min == pytest.approx(320 * 0.1 / 0.5)
    assert r.ndisp == 128 - 64 + 1
    assert r.dz_near_1px == pytest.approx(0.25 ** 2 / 32.0)
    assert r.dz_far_sub == pytest.approx(0.5 ** 2 / 32.0 * 0.25)
    assert rows[0].dz_far_1px == pytest.approx(2 * r.dz_far_1px)  # half the baseline, twice the step
    # A depth step of 1 px really is the depth difference of neighbouring disparities.
    z = 0.4
    d = f * 0.1 / z
    assert depth_step(z, f, 0.1) == pytest.approx(f * 0.1 / (d - 1) - z, rel=0.02)


def test_table_and_plot(tmp_path):
    f, rows = plan_rig(70.0, 640, (0.25, 0.6), parse_range("0.04:0.12"), 0.25)
    text = format_plan(f, rows, (0.25, 0.6), 0.25, 640)
    assert "baseline mm" in text and len(text.splitlines()) == 2 + 5 + 1
    assert "120.0" in text
    plot_plan(tmp_path / "plan.png", f, rows, (0.25, 0.6), 0.25)
    assert (tmp_path / "plan.png").read_bytes()[:4] == b"\x89PNG"


def test_parse_range():
    assert parse_range("0.04:0.12", 5) == pytest.approx([0.04, 0.06, 0.08, 0.10, 0.12])
    assert parse_range("0.04:0.12:0.04") == pytest.approx([0.04, 0.08, 0.12])
    assert parse_range("0.06") == [0.06]
    with pytest.raises(ValueRangeError, match="backwards"):
        parse_range("0.2:0.1")
    with pytest.raises(ValueRangeError, match="range like"):
        parse_range("a:b")


def test_bad_plan_input():
    with pytest.raises(ValueRangeError, match="z_min < z_max"):
        plan_rig(70, 640, (0.6, 0.25), [0.05])
    with pytest.raises(ValueRangeError, match="hfov"):
        focal_from_hfov(180, 640)
    with pytest.raises(ValueRangeError, match="baselines"):
        plan_rig(70, 640, (0.2, 0.5), [0.0])
    assert math.isfinite(focal_from_hfov(70, 640))
