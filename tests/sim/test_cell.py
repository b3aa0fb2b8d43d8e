"""The simulated cell: arm geometry equals FK, frames and calibration, reach, truth, cameras."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import math

import numpy as np
import pytest

from rapnet.arm.cell import load_cell, load_transform
from rapnet.arm.kinematics import fk, ik
from rapnet.errors import UnreachableError
from rapnet.io import load_calibration
from rapnet.render.rig import RenderRig, project
from rapnet.sim import HandoverPath, SimCell, default_sim_cell_path
from rapnet.sim.world import T_world_base_of

SMALL = RenderRig(160, 120, 80.0 / math.tan(math.radians(35.0)), 0.06)   # the 640x480 rig at 1/4


@pytest.fixture(scope="module")
def sim():
    with SimCell(seed=5, bricks=5, rig=SMALL) as s:
        yield s


def test_arm_bodies_match_fk(sim):
    import mujoco

    rng = np.random.default_rng(0)
    site = sim.model.site("arm_tool").id
    worst = 0.0
    for _ in range(200):
        q = np.array([rng.uniform(j.lo, j.hi) for j in sim.cell.arm.joints])
        sim.set_arm(q)
        mujoco.mj_kinematics(sim.model, sim.data)
        p_base = sim.T_base_world[:3, :3] @ sim.data.site_xpos[site] + sim.T_base_world[:3, 3]
        p_fk, yaw = fk(sim.cell.arm, q)
        worst = max(worst, float(np.abs(p_base - p_fk).max()))
        R = sim.T_base_world[:3, :3] @ sim.data.site_xmat[site].reshape(3, 3)
        assert R[2, 2] == pytest.approx(1.0, abs=1e-9)                       # the cup stays vertical
        assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(yaw, abs=1e-9)  # tool yaw = base + wrist
    assert worst < 1e-4
    sim.set_arm(sim.cell.view_pose)


def test_world_frame_puts_the_tray_centre_at_the_origin(sim):
    T = T_world_base_of(sim.cell)
    assert np.allclose(T[:3, :3] @ sim.cell.tray_centre + T[:3, 3], 0.0)
    for b in sim.cell.bins:   # each sorting bin stands where the cell config says (base frame)
        c = sim.model.body(f"sortbin_{b.name}").pos
        assert np.allclose(sim.T_base_world[:3, :3] @ c + sim.T_base_world[:3, 3], b.centre, atol=1e-9)


def test_bundled_calibration_is_the_worlds(sim, tmp_path):
    cell = load_cell(default_sim_cell_path())
    assert np.allclose(cell.T_base_cam, sim.T_base_cam, atol=1e-8)
    # cell_sim.yaml is cell.yaml with the simulated mount: nothing else may drift
    real = load_cell()
    for f in ("tray_centre", "tray_inner", "view_pose"):
        assert np.array_equal(getattr(cell, f), getattr(real, f))
    assert [(b.name, b.classes) for b in cell.bins] == [(b.name, b.classes) for b in real.bins]
    paths = sim.write_calibration(tmp_path)
    assert np.allclose(load_transform(paths["T_base_cam"]), sim.T_base_cam, atol=1e-8)
    cal = load_calibration(paths["rig"])
    assert cal.image_size == (160, 120) and cal.K1[0, 0] == pytest.approx(SMALL.focal_px)


def test_whole_tray_and_bins_are_reachable(sim):
    c = sim.cell
    floor = 0.006 + 0.0096   # top of a brick lying on the tray floor
    for fx in np.linspace(-0.5, 0.5, 7):
        for fy in np.linspace(-0.5, 0.5, 9):
            xy = c.tray_centre[:2] + [fx * c.tray_inner[0], fy * c.tray_inner[1]]
            for z in (floor, floor + c.approach, c.safe_height):
                ik(c.arm, [*xy, z], 0.0, yaw_period=math.pi)
    for b in c.bins:
        ik(c.arm, [*b.centre[:2], c.place_height], 0.0)
        ik(c.arm, [*b.centre[:2], c.safe_height], 0.0)
    with pytest.raises(UnreachableError):   # the check can fail: 40 cm out is beyond reach
        ik(c.arm, [0.40, 0.0, floor], 0.0)


def test_bricks_settle_in_the_tray_with_their_true_labels(sim):
    objs = sim.truth()
    assert len(objs) == 5
    for o in objs:
        assert o.region == "tray" and o.label == f"{o.colour}/{o.size}"
        assert 0.006 < o.position[2] < 0.05
        assert o.top[2] >= o.position[2] and np.allclose(o.T_base_obj[:3, 3], o.position)
        sim.cell.bin_for(o.label)   # every brick has a bin


def test_capture_is_a_rectified_bgr_pair(sim):
    pair = sim.capture()
    assert pair.rectified and pair.left.shape == (120, 160, 3) and pair.left.dtype == np.uint8
    assert pair.calibration.image_size == (160, 120)
    tv = sim.truth_views()
    # BGR: the channel order is reversed against the clean RGB render (up to sensor effects)
    assert np.abs(pair.left[..., ::-1].astype(float) - tv.left_rgb).mean() < np.abs(
        pair.left.astype(float) - tv.left_rgb).mean()
    assert not np.array_equal(pair.left, sim.capture().left)   # fresh noise in every frame


def _tray_pixels(sim):
    c = sim.cell
    L, W = c.tray_inner / 2
    corners = np.array([[x, y, 0.006] for x in (-L, L) for y in (-W, W)])
    uv = project(sim.rig, sim.T_world_cam, corners)
    u0, v0 = np.floor(uv[:, :2].min(axis=0)).astype(int)
    u1, v1 = np.ceil(uv[:, :2].max(axis=0)).astype(int)
    return slice(max(v0, 0), v1 + 1), slice(max(u0, 0), u1 + 1)


def test_view_pose_keeps_the_arm_out_of_the_tray(sim):
    rows, cols = _tray_pixels(sim)
    sim.set_arm(sim.cell.view_pose)
    tv = sim.truth_views()
    assert tv.arm[rows, cols].sum() == 0
    counts = np.bincount(tv.masks.ravel(), minlength=100)
    assert all(counts[o.id] > 0 for o in sim.truth())   # every brick is seen
    sim.set_arm(ik(sim.cell.arm, [*sim.cell.tray_centre[:2], 0.06], 0.0))   # over the tray: it is seen
    assert sim.truth_views().arm[rows, cols].sum() > 50
    sim.set_arm(sim.cell.view_pose)


def test_handover_brick_follows_its_path_within_reach():
    h = HandoverPath()
    with SimCell(seed=2, bricks=1, rig=SMALL, handover=h, settle=False) as s:
        for _ in range(3):
            s.step(50)
            o = next(o for o in s.truth() if o.id == s.handover_id)
            p, yaw = h.pose(s.sim_time)
            assert o.region == "handover" and np.allclose(o.position, p, atol=1e-6)
            assert math.cos(o.yaw - yaw) > 0.9999
        for t in np.linspace(0, h.period_s, 25):   # the gripper can reach every point of the path
            ik(s.cell.arm, h.pose(t)[0], h.pose(t)[1], tool="gripper", yaw_period=math.pi)
        assert (s.truth_views().masks == s.handover_id).sum() > 0   # rendered like the rest


@pytest.mark.slow
def test_full_size_pair_shows_the_bricks_at_the_view_pose():
    with SimCell(seed=1) as s:
        pair = s.capture()
        assert pair.left.shape == (480, 640, 3) and pair.right.shape == (480, 640, 3)
        assert pair.left.dtype == np.uint8
        tv = s.truth_views()
        ids = [o.id for o in s.truth()]
        visible = np.isin(tv.masks, ids).sum()
        assert visible > 2000 and not tv.arm[_tray_pixels(s)].any()


def test_demo_writes_the_views_and_lists_the_truth(tmp_path, capsys):
    from rapnet.sim.demo import main

    assert main(["--png", str(tmp_path / "l.png"), "--overview", str(tmp_path / "o.png"), "--size", "160x120",
                 "--bricks", "3", "--handover"]) == 0
    import cv2

    assert cv2.imread(str(tmp_path / "l.png")).shape == (120, 160, 3)
    assert cv2.imread(str(tmp_path / "o.png")).shape == (120, 160, 3)
    out = capsys.readouterr().out
    assert out.count(" tray ") == 3 and "handover" in out
    with pytest.raises(SystemExit):
        main(["--size", "big"])
