
import numpy as np
import pytest

from rapnet.errors import CalibrationError, DatasetError
from rapnet.io import (
    iter_scenes,
    load_calibration,
    open_dataset,
    read_ply,
    save_calibration,
    write_disparity,
    write_disparity_png,
    write_image,
    write_ply,
)
from rapnet.types import StereoCalibration


def test_shared_layout(shared_stereo):
    samples = open_dataset(shared_stereo / "middlebury2001")
    names = {s.name for s in samples}
    assert {"tsukuba", "venus"} <= names
    ts = next(s for s in samples if s.name == "tsukuba")
    assert ts.ndisp == 16 and ts.dataset == "middlebury2001"
    assert ts.nonocc is not None and ts.nonocc.dtype == bool
    assert np.isnan(ts.gt).any()  # +inf unknown became NaN


def test_one_scene_folder(shared_stereo):
    (s,) = list(iter_scenes(shared_stereo / "middlebury2003_quarter" / "cones"))
    assert s.name == "cones" and s.dataset == "middlebury2003_quarter"


def test_middeval3_layout(tmp_path):
    scene = tmp_path / "MiddEval3" / "Toy"
    img = np.zeros((8, 12, 3), np.uint8)
    write_image(scene / "im0.png", img)
    write_image(scene / "im1.png", img)
    write_disparity(scene / "disp0GT.pfm", np.full((8, 12), 3.0, np.float32))
    write_image(scene / "mask0nocc.png", np.full((8, 12), 255, np.uint8))
    (scene / "calib.txt").write_text(
        "cam0=[100 0 6; 0 100 4; 0 0 1]\ncam1=[100 0 6; 0 100 4; 0 0 1]\nbaseline=120.5\nndisp=32\n"
    )
    (s,) = open_dataset(tmp_path / "MiddEval3")
    assert s.ndisp == 32 and s.nonocc.all() and s.meta["baseline_m"] == pytest.approx(0.1205)
    assert s.meta["focal_px"] == 100


def test_kitti_layout(tmp_path):
    img = np.zeros((4, 6, 3), np.uint8)
    for sub in ("image_2", "image_3"):
        write_image(tmp_path / sub / "000000_10.png", img)
    d = np.full((4, 6), 2.0, np.float32)
    d[0, 0] = np.nan
    write_disparity_png(tmp_path / "disp_occ_0" / "000000_10.png", d)
    (s,) = open_dataset(tmp_path)
    assert s.name == "000000_10" and np.isnan(s.gt[0, 0]) and s.gt[1, 1] == 2.0


def test_empty_folder_raises(tmp_path):
    with pytest.raises(DatasetError, match="no scenes"):
        open_dataset(tmp_path)
    with pytest.raises(DatasetError, match="not found"):
        open_dataset(tmp_path / "nope")


def test_calibration_round_trip(tmp_path):
    c = StereoCalibration.ideal(640, 480, 70.0, 0.06)
    save_calibration(tmp_path / "rig.yaml", c)
    back = load_calibration(tmp_path / "rig.yaml")
    assert back.image_size == (640, 480)
    np.testing.assert_allclose(back.P2, c.P2)
    assert back.baseline_m == pytest.approx(0.06) and back.focal_px == pytest.approx(c.focal_px)


def test_calibration_missing_field(tmp_path):
    (tmp_path / "bad.yaml").write_text("%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n")
    with pytest.raises(CalibrationError, match="'K1' is missing"):
        load_calibration(tmp_path / "bad.yaml")


def test_ply_round_trip(tmp_path, rng):
    pts = rng.normal(size=(10, 3)).astype(np.float32)
    pts[3] = np.nan
    col = rng.integers(0, 255, size=(10, 3)).astype(np.uint8)
    write_ply(tmp_path / "c.ply", pts, col)
    p, c = read_ply(tmp_path / "c.ply")
    assert p.shape == (9, 3)
    np.testing.assert_array_equal(p, np.delete(pts, 3, axis=0))
    np.testing.assert_array_equal(c, np.delete(col, 3, axis=0))


def test_write_scene_round_trip(tmp_path, rng):
    from rapnet.io import read_scene, write_scene

    left = rng.integers(0, 255, (6, 8, 3)).astype(np.uint8)
    gt = np.full((6, 8), 2.5, np.float32)
    gt[0, 0] = np.nan
    nonocc = np.ones((6, 8), bool)
    nonocc[1, 1] = False
    write_scene(tmp_path / "set" / "s0", left, left[:, ::-1], gt, nonocc, {"ndisp": 16})
    s = read_scene(tmp_path / "set" / "s0")
    np.testing.assert_array_equal(s.left, left)
    assert s.ndisp == 16 and s.dataset == "set" and np.isnan(s.gt[0, 0]) and s.gt[2, 2] == 2.5
    assert not s.nonocc[1, 1] and s.nonocc[2, 2]
