import math

import numpy as np
import pytest

from rapnet.arm.cell import load_cell, load_transform
from rapnet.arm.handeye import (T_base_cam_on_arm, T_base_tool, check_spread, collect_pairs, fit_handeye,
                                fit_rigid, read_pairs_csv, spread_points, write_pairs_csv, write_transform)
from rapnet.arm.kinematics import fk, load_arm
from rapnet.errors import CalibrationError, FormatError, ShapeError


def _transform(rx, ry, rz, t):
    def rot(axis, a):
        c, s = math.cos(a), math.sin(a)
        i, j = [k for k in range(3) if k != axis]
        R = np.eye(3)
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        return R
    T = np.eye(4)
    T[:3, :3] = rot(2, rz) @ rot(1, ry) @ rot(0, rx)
    T[:3, 3] = t
    return T


# A camera 0.5 m above the tray looking down, a little tilted.
T_TRUE = _transform(math.pi + 0.15, 0.1, 1.4, [0.25, 0.02, 0.55])


def _pairs(n=20, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    base = rng.uniform([0.16, -0.1, 0.0], [0.31, 0.1, 0.09], (n, 3))
    T_cam_base = np.linalg.inv(T_TRUE)
    cam = base @ T_cam_base[:3, :3].T + T_cam_base[:3, 3] + rng.normal(0, noise, (n, 3))
    return base, cam


def test_exact_pairs_give_the_transform_back():
    base, cam = _pairs()
    fit = fit_handeye(base, cam)
    assert np.abs(fit.T_base_cam - T_TRUE).max() < 1e-10 and fit.rms < 1e-12


def test_noisy_pairs_within_tolerance():
    base, cam = _pairs(n=30, noise=0.0005)
    fit = fit_handeye(base, cam)
    angle = math.acos(min(1.0, (np.trace(fit.T_base_cam[:3, :3].T @ T_TRUE[:3, :3]) - 1) / 2))
    # what matters: fresh points of the work volume map to the base frame within 1 mm
    fresh, fresh_cam = _pairs(n=200, seed=9)
    mapped = fresh_cam @ fit.T_base_cam[:3, :3].T + fit.T_base_cam[:3, 3]
    assert np.linalg.norm(mapped - fresh, axis=1).max() < 0.001
    assert math.degrees(angle) < 0.5
    assert 0.0004 < fit.rms < 0.0012      # about sqrt(3) * noise
    assert fit.max >= fit.rms


def test_ransac_drops_outliers_and_plain_fit_does_not():
    base, cam = _pairs(n=20, noise=0.0003, seed=3)
    cam[[2, 11]] += [0.03, -0.02, 0.04]       # two stereo blunders
    plain = fit_handeye(base, cam)
    robust = fit_handeye(base, cam, ransac_threshold=0.003)
    assert plain.rms > 0.005
    assert not robust.inliers[2] and not robust.inliers[11] and robust.inliers.sum() == 18
    assert np.linalg.norm(robust.T_base_cam[:3, 3] - T_TRUE[:3, 3]) < 0.005
    assert np.linalg.norm(plain.T_base_cam[:3, 3] - T_TRUE[:3, 3]) > 0.01
    assert "2 rejected" in robust.summary()


def test_fit_rigid_never_returns_a_reflection():
    base, cam = _pairs(n=8)
    T = fit_rigid(base, cam * [1, 1, -1])          # a mirrored set: best rotation, not a reflection
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)


@pytest.mark.parametrize("kind,match", [("coplanar", "coplanar"), ("collinear", "collinear"), ("few", "at least 6")])
def test_degenerate_sets_are_refused(kind, match):
    base, cam = _pairs(n=12)
    if kind == "coplanar":
        base[:, 2] = 0.05
    elif kind == "collinear":
        base = np.outer(np.linspace(0, 0.1, 12), [1, 0.5, 0.2]) + [0.2, 0, 0]
    else:
        base, cam = base[:5], cam[:5]
    with pytest.raises(CalibrationError, match=match):
        fit_handeye(base, cam)


def test_bad_input_shapes_and_nan():
    with pytest.raises(ShapeError):
        fit_handeye(np.zeros((6, 2)), np.zeros((6, 2)))
    base, cam = _pairs(n=8)
    cam[0, 0] = np.nan
    with pytest.raises(CalibrationError, match="NaN"):
        fit_handeye(base, cam)


def test_yaml_is_readable_by_the_cell_and_csv_round_trips(tmp_path):
    base, cam = _pairs(n=10, noise=0.0002)
    write_pairs_csv(tmp_path / "pairs.csv", base, cam)
    b2, c2 = read_pairs_csv(tmp_path / "pairs.csv")
    assert np.abs(b2 - base).max() < 1e-7 and np.abs(c2 - cam).max() < 1e-7
    fit = fit_handeye(b2, c2)
    write_transform(tmp_path / "T.yaml", fit)
    assert np.abs(load_transform(tmp_path / "T.yaml") - fit.T_base_cam).max() < 1e-12
    (tmp_path / "bad.csv").write_text("x_base,y_base\n1,2\n")
    with pytest.raises(FormatError, match="missing column"):
        read_pairs_csv(tmp_path / "bad.csv")


def test_on_arm_mount_composes_tool_and_camera():
    arm = load_arm()
    q = [0.3, 0.4, 0.2, -0.5]
    T = T_base_tool(arm, q)
    p, yaw = fk(arm, q)
    assert T[:3, 3] == pytest.approx(p) and math.atan2(T[1, 0], T[0, 0]) == pytest.approx(yaw)
    T_tool_cam = _transform(math.pi, 0, 0, [0.03, 0, 0.05])
    pt_cam = np.array([0.0, 0.0, 0.2, 1.0])       # 0.2 m in front of the camera
    got = T_base_cam_on_arm(arm, q, T_tool_cam) @ pt_cam
    assert got[:3] == pytest.approx((T @ (T_tool_cam @ pt_cam))[:3])
    assert got[2] == pytest.approx(p[2] + 0.05 - 0.2)   # the camera looks straight down


def test_collect_pairs_drives_to_spread_points_and_fits(recording_driver):
    arm = load_arm()
    cell = load_cell()
    pts = spread_points(arm, cell.tray_centre + [0, 0, 0.05], [0.06, 0.09, 0.04], n=10)
    check_spread(pts)                               # well spread, not coplanar
    d = recording_driver(arm)
    T_cam_base = np.linalg.inv(T_TRUE)
    state = {"n": 0}

    def locate(_images):
        state["n"] += 1
        if state["n"] == 4:
            return None                             # the marker was not seen once
        p, _ = d.pose()
        return T_cam_base[:3, :3] @ p + T_cam_base[:3, 3]

    with d:
        pairs = collect_pairs(d, locate, pts)
    assert len(d.sent) == 10 and len(pairs.base) == 9 and len(pairs.skipped) == 1
    fit = fit_handeye(pairs.base, pairs.cam)
    assert np.abs(fit.T_base_cam - T_TRUE).max() < 1e-9


def test_agrees_with_opencvs_umeyama():
    cv2 = pytest.importorskip("cv2")
    base, cam = _pairs(n=30, noise=0.0005, seed=4)
    ours = fit_rigid(base, cam)
    T, scale = cv2.estimateAffine3D(cam, base, force_rotation=True)   # Umeyama, with a scale
    angle = math.acos(min(1.0, (np.trace(ours[:3, :3].T @ T[:, :3]) - 1) / 2))
    assert math.degrees(angle) < 0.05 and abs(scale - 1) < 0.01
