"""The sim-cell scoring of the localisation suite: truth in the base frame, matching by instance masks."""

import math
from types import SimpleNamespace

import numpy as np

from rapnet.bench.localisation import score_scene, sim_scene, summarise
from rapnet.perception.types import Detection, Status, Target
from rapnet.roi import Box
from rapnet.sim.truth import TrueObject
from rapnet.types import StereoCalibration


def _fake_sim():
    """A camera 0.4 m above the base origin looking straight down, one upright 2x4 brick under it."""
    calib = StereoCalibration.ideal(320, 240, 70.0, 0.06)
    T_base_cam = np.eye(4)
    T_base_cam[:3, :3] = np.diag([1.0, -1.0, -1.0])  # camera z down, x along base x
    T_base_cam[:3, 3] = [0.0, 0.0, 0.4]
    dims = np.array([0.0318, 0.0158, 0.0096])
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, dims[2] / 2]
    brick = TrueObject(7, "brick_2x4", "bright_red", "2x4", "bright_red/2x4", dims, T, T[:3, 3].copy(), 0.0,
                       np.array([0.0, 0.0, dims[2]]), True, "tray")
    masks = np.zeros((240, 320), np.uint16)
    cx, cy = calib.principal_point
    z = 0.4 - dims[2]
    f = calib.focal_px
    hx, hy = f * dims[0] / 2 / z, f * dims[1] / 2 / z
    masks[int(cy - hy) + 1:int(cy + hy), int(cx - hx) + 1:int(cx + hx)] = 7
    return SimpleNamespace(T_base_cam=T_base_cam, truth=lambda: [brick], rig=SimpleNamespace(calibration=lambda: calib),
                           truth_views=lambda: SimpleNamespace(masks=masks)), masks


def _target(mask, centre_base, T_base_cam, size="2x4"):
    det = Detection(box=Box(0, 0, 1, 1), colour="bright_red", score=1.0, mask=mask, size=size)
    t = Target(1, det, Status.OK)
    T_cam_base = np.linalg.inv(T_base_cam)
    t.centre_base_m = np.asarray(centre_base, np.float64)
    t.centre_cam_m = T_cam_base[:3, :3] @ t.centre_base_m + T_cam_base[:3, 3]
    t.yaw_cam_rad = 0.0
    return t


def test_sim_scene_scores_in_the_base_frame():
    sim, masks = _fake_sim()
    img = np.zeros((240, 320, 3), np.uint8)
    sc = sim_scene(sim, img, img)
    (row,) = [r for r in score_scene(sc, [_target(masks == 7, [0.0, 0.002, 0.0096], sim.T_base_cam)])
              if r["kind"] == "brick"]
    assert row["found"] and row["counted"] and row["size_est"] == "2x4"
    assert math.isclose(row["pos_err_mm"], 2.0, abs_tol=1e-6)
    assert row["yaw_err_deg"] < 1e-6


def test_sim_scene_phantom_lowers_precision():
    sim, masks = _fake_sim()
    img = np.zeros((240, 320, 3), np.uint8)
    sc = sim_scene(sim, img, img)
    phantom = np.zeros_like(masks, bool)
    phantom[5:20, 5:30] = True
    rows = score_scene(sc, [_target(masks == 7, [0.0, 0.0, 0.0096], sim.T_base_cam), _target(phantom, [0.1, 0, 0], sim.T_base_cam)])
    s = summarise(rows, 1.0, 1)
    assert s["recall"] == 1.0 and s["precision"] == 0.5 and s["median_position_error_mm"] < 1e-6


def test_a_class_is_right_only_with_its_colour_and_its_size():
    def brick(colour_est, size_est):
        return {"kind": "brick", "counted": True, "found": True, "colour": "bright_red", "size": "2x4",
                "colour_est": colour_est, "size_est": size_est, "pos_err_mm": 1.0, "yaw_err_deg": 1.0}
    rows = [brick("bright_red", "2x4"), brick("dark_red", "2x4"), brick("bright_red", "2x2")]
    s = summarise(rows, 1.0, 1)
    assert s["class_accuracy"] == round(1 / 3, 4)
    assert s["size_accuracy"] == round(2 / 3, 4) and s["colour_accuracy"] == round(2 / 3, 4)


def test_the_class_accuracy_of_the_found_counts_a_brick_found_but_not_located_as_wrong():
    right = {"kind": "brick", "counted": True, "found": True, "colour": "bright_red", "size": "2x4",
             "colour_est": "bright_red", "size_est": "2x4", "pos_err_mm": 1.0, "yaw_err_deg": 1.0}
    unsized = {**right, "size_est": None}
    del unsized["pos_err_mm"], unsized["yaw_err_deg"]   # found, of no size: no position
    missed = {"kind": "brick", "counted": True, "found": False, "colour": "bright_red", "size": "2x4"}
    s = summarise([right, unsized, missed], 1.0, 1)
    assert s["class_accuracy"] == 1.0 and s["located"] == 1   # the located bricks alone
    assert s["class_accuracy_of_found"] == 0.5 and s["recall"] == round(2 / 3, 4)   # the missed one is recall's
