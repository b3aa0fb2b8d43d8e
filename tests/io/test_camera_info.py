import numpy as np
import pytest
import yaml

from rapnet.calib.rectify import stereo_rectify
from rapnet.errors import CalibrationError, FormatError
from rapnet.io.camera_info import (camera_info_dict, load_camera_info, load_stereo_camera_info,
                                   save_camera_info, save_stereo_camera_info)
from rapnet.types import StereoCalibration


@pytest.fixture
def calib():
    K1 = np.array([[300.0, 0, 161], [0, 301, 119], [0, 0, 1]])
    K2 = np.array([[303.0, 0, 158], [0, 302, 121], [0, 0, 1]])
    import cv2

    R = cv2.Rodrigues(np.array([0.01, -0.02, 0.005]))[0]
    raw = StereoCalibration(K1, [-0.1, 0.02, 0.001, 0, 0], K2, [-0.12, 0.03, 0, 0.001, 0], R,
                            [-0.07, 0.001, 0.002], (320, 240))
    return stereo_rectify(raw)


def test_round_trip_rebuilds_rig(calib, tmp_path):
    save_stereo_camera_info(tmp_path / "left.yaml", tmp_path / "right.yaml", calib)
    back = load_stereo_camera_info(tmp_path / "left.yaml", tmp_path / "right.yaml", (320, 240))
    for name in ("K1", "D1", "K2", "D2", "R1", "R2", "P1", "P2", "R", "T", "Q"):
        np.testing.assert_allclose(getattr(back, name), getattr(calib, name), atol=1e-9, err_msg=name)
    assert back.baseline_m == pytest.approx(calib.baseline_m) and back.image_size == (320, 240)


def test_ros_layout(calib, tmp_path):
    save_camera_info(tmp_path / "right.yaml", calib, 2)
    data = yaml.safe_load((tmp_path / "right.yaml").read_text())
    assert data["distortion_model"] == "plumb_bob" and data["camera_name"] == "right"
    assert data["projection_matrix"]["rows"] == 3 and data["projection_matrix"]["cols"] == 4
    P = np.array(data["projection_matrix"]["data"]).reshape(3, 4)
    assert P[0, 3] == pytest.approx(-P[0, 0] * calib.baseline_m)  # ROS: Tx = -fx * B
    assert len(data["distortion_coefficients"]["data"]) == 5


def test_other_resolution(calib, tmp_path):
    save_camera_info(tmp_path / "left.yaml", calib, 1)
    with pytest.raises(CalibrationError, match="is for 320x240 images, expected 640x480"):
        load_camera_info(tmp_path / "left.yaml", (640, 480))


def test_bad_files(calib, tmp_path):
    d = camera_info_dict(calib, 1)
    d["extra"] = 1
    (tmp_path / "a.yaml").write_text(yaml.safe_dump(d))
    with pytest.raises(CalibrationError, match="unknown keys \\['extra'\\]"):
        load_camera_info(tmp_path / "a.yaml")
    d = camera_info_dict(calib, 1)
    d["camera_matrix"]["data"] = d["camera_matrix"]["data"][:8]
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(d))
    with pytest.raises(CalibrationError, match="'camera_matrix' needs 3x3 values, got 8"):
        load_camera_info(tmp_path / "b.yaml")
    (tmp_path / "c.yaml").write_text("- just\n- a list\n")
    with pytest.raises(FormatError, match="camera_info mapping"):
        load_camera_info(tmp_path / "c.yaml")
    (tmp_path / "d.yaml").write_text("!!python/object:os.system {}\n")
    with pytest.raises(FormatError, match="not valid YAML"):
        load_camera_info(tmp_path / "d.yaml")
    with pytest.raises(CalibrationError, match="not found"):
        load_camera_info(tmp_path / "none.yaml")
    save_camera_info(tmp_path / "l.yaml", calib, 1)
    with pytest.raises(CalibrationError, match="no baseline"):
        load_stereo_camera_info(tmp_path / "l.yaml", tmp_path / "l.yaml")


def test_unrectified_refused(calib):
    raw = StereoCalibration(calib.K1, calib.D1, calib.K2, calib.D2, calib.R, calib.T, calib.image_size)
    with pytest.raises(CalibrationError, match="rectify"):
        camera_info_dict(raw, 1)
