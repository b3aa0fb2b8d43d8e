import math

import numpy as np
import pytest

from rapnet.arm.cell import load_cell
from rapnet.arm.kinematics import fk, load_arm
from rapnet.arm.workspace import plot_workspace, reach_at_height, reachable, reachable_rz
from rapnet.errors import ShapeError


@pytest.fixture(scope="module")
def arm():
    return load_arm()


def _radius(arm, q):
    p, _ = fk(arm, q)
    return math.hypot(p[0], p[1]), p[2]


def test_annulus_ends_are_reachable_and_just_beyond_is_not(arm):
    for z in (-0.05, 0.0, 0.02, 0.09, 0.2):
        iv = reach_at_height(arm, z)
        assert len(iv) >= 1
        for lo, hi in iv:
            assert reachable_rz(arm, [lo + 1e-6, hi - 1e-6], z).all()
            assert reachable(arm, [[lo + 1e-6, 0, z], [0, hi - 1e-6, z]]).all()
        assert not reachable_rz(arm, [iv[0][0] - 1e-4, iv[-1][1] + 1e-4], z).any()


def test_outer_reach_at_shoulder_height_is_both_links_stretched(arm):
    t = arm.tool()
    z = arm.shoulder_height - t.down          # forearm end level with the shoulder
    iv = reach_at_height(arm, z)
    # rear arm at 90 deg (its limit) lies level: r = L1 + L2 cos(0) + forward
    assert iv[-1][1] == pytest.approx(arm.rear_arm + arm.forearm + t.forward, abs=1e-9)


def test_nothing_reachable_above_the_arm(arm):
    assert reach_at_height(arm, 1.0) == []
    assert not reachable_rz(arm, np.linspace(0, 0.5, 50), 1.0).any()


def test_annulus_matches_joint_space_samples(arm):
    rng = np.random.default_rng(0)
    lo = np.array([j.lo for j in arm.joints]); hi = np.array([j.hi for j in arm.joints])
    for q in rng.uniform(lo, hi, size=(150, 4)):
        r, z = _radius(arm, q)
        assert any(a - 1e-7 <= r <= b + 1e-7 for a, b in reach_at_height(arm, z)), (q, r, z)


def test_grid_check_agrees_with_ik(arm):
    rng = np.random.default_rng(1)
    r = rng.uniform(0.0, 0.4, 2000)
    z = rng.uniform(-0.15, 0.35, 2000)
    pts = np.stack([r, np.zeros_like(r), z], 1)
    assert np.array_equal(reachable_rz(arm, r, z), reachable(arm, pts))
    with pytest.raises(ShapeError):
        reachable(arm, np.zeros((3, 2)))


def test_plot_is_written(tmp_path, arm):
    cell = load_cell()
    out = tmp_path / "ws.png"
    plot_workspace(out, arm, cell, heights=[0.0, cell.safe_height], resolution=0.005)
    assert out.stat().st_size > 10_000 and out.read_bytes()[:4] == b"\x89PNG"
