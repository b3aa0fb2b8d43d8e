import json

import cv2
import numpy as np
import pytest

from rapnet.cli import main
from rapnet.io.calibration import load_calibration
from rapnet.io.camera_info import load_stereo_camera_info


@pytest.fixture(scope="module")
def view_dirs(tmp_path_factory, views):
    root = tmp_path_factory.mktemp("views")
    for side, imgs in (("L", views.left), ("R", views.right)):
        (root / side).mkdir()
        for i, img in enumerate(imgs):
            cv2.imwrite(str(root / side / f"{i:02d}.png"), img)
    return root


def test_calibrate_command(view_dirs, tmp_path, rig, capsys):
    out = tmp_path / "rig.yaml"
    rc = main(["calibrate", "--left", str(view_dirs / "L" / "*.png"), "--right", str(view_dirs / "R" / "*.png"),
               "--board", "9x6", "--square", "0.02", "--out", str(out), "--report", str(tmp_path / "r.json"),
               "--ros-dir", str(tmp_path / "ros"), "--photometric", str(tmp_path / "p.json"),
               "--plot", str(tmp_path / "r.png"), "--drop-outliers"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "rectified epipolar" in text and "09.png" in text
    calib = load_calibration(out)
    assert calib.K1[0, 0] == pytest.approx(rig.calib.K1[0, 0], rel=0.005)
    assert calib.baseline_m == pytest.approx(0.06, rel=0.01)
    ros = load_stereo_camera_info(tmp_path / "ros" / "left.yaml", tmp_path / "ros" / "right.yaml")
    np.testing.assert_allclose(ros.T, calib.T, atol=1e-9)
    assert json.loads((tmp_path / "r.json").read_text())["n_views"] == 10
    assert json.loads((tmp_path / "p.json").read_text())["gain"][0] == pytest.approx(1.25, rel=0.02)
    assert (tmp_path / "r.png").is_file()


def test_calibrate_bad_input(view_dirs, tmp_path, capsys):
    base = ["calibrate", "--square", "0.02", "--out", str(tmp_path / "x.yaml")]
    rc = main(base + ["--left", str(view_dirs / "L" / "*.png"), "--right", str(view_dirs / "R" / "0[0-8].png"),
                      "--board", "9x6"])
    assert rc == 2 and "10 left views but 9 right views" in capsys.readouterr().err
    rc = main(base + ["--left", str(view_dirs / "L" / "*.jpg"), "--right", str(view_dirs / "R" / "*.png"),
                      "--board", "9x6"])
    assert rc == 2 and "no files match" in capsys.readouterr().err
    rc = main(base + ["--left", str(view_dirs / "L" / "0[0-2].png"), "--right", str(view_dirs / "R" / "0[0-2].png"),
                      "--board", "10x7"])
    assert rc == 2 and "use --board 9x6" in capsys.readouterr().err
    assert not (tmp_path / "x.yaml").exists()


def test_rig_plan_command(tmp_path, capsys):
    rc = main(["rig", "plan", "--hfov", "70", "--width", "640", "--z", "0.25:0.6", "--baseline", "0.04:0.12",
               "--subpixel", "0.25", "--plot", str(tmp_path / "plan.png")])
    assert rc == 0
    text = capsys.readouterr().out
    assert "focal 457.0 px" in text and text.count("\n") >= 8
    assert (tmp_path / "plan.png").is_file()
    assert main(["rig", "plan", "--hfov", "70", "--width", "640", "--z", "0.6", "--baseline", "0.1"]) == 2
