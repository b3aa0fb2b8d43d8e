"""`rapnet disparity` on tiny files and on the bundled pair."""

from __future__ import annotations

import numpy as np

from rapnet.cli import main
from rapnet.io import read_disparity, read_image, write_image


def test_disparity_on_files(tmp_path, capsys):
    rng = np.random.default_rng(0)
    wide = rng.integers(0, 256, (24, 64), dtype=np.uint8)
    write_image(tmp_path / "l.png", wide[:, :58])
    write_image(tmp_path / "r.png", wide[:, 6:64])
    rc = main(["disparity", str(tmp_path / "l.png"), str(tmp_path / "r.png"), "--method", "sad",
               "--ndisp", "10", "--out", str(tmp_path / "d.pfm"), "--png", str(tmp_path / "d.png")])
    assert rc == 0
    d = read_disparity(tmp_path / "d.pfm")
    assert d.shape == (24, 58) and (d[5:-5, 14:-5] == 6).all()
    assert read_image(tmp_path / "d.png").shape == (24, 58, 3)
    out = capsys.readouterr().out
    assert "s/MPix" in out and "density 100.0 %" in out
    assert not list(tmp_path.glob(".*tmp*"))  # nothing half-written left behind


def test_bundled_pair_prints_bad2_and_depth(tmp_path, capsys):
    assert main(["disparity", "--method", "sad", "--out", str(tmp_path / "t.png")]) == 0
    out = capsys.readouterr().out
    assert "640x480, disparities [0, 80)" in out and "bad-2" in out
    assert "depth with rig.yaml" in out
    # The tray sits about half a metre below the camera of the course rig.
    median = float(out.split("median ")[1].split(" m")[0])
    assert 0.2 < median < 1.0
    assert read_disparity(tmp_path / "t.png").shape == (480, 640)


def test_pair_beside_tsukuba_prints_bad2(capsys, shared_stereo):
    scene = shared_stereo / "middlebury2001" / "tsukuba"
    assert main(["disparity", str(scene / "left.png"), str(scene / "right.png"), "--method", "sad"]) == 0
    out = capsys.readouterr().out
    assert "384x288, disparities [0, 16)" in out and "bad-2" in out and "depth with" not in out


def test_errors_exit_2(capsys):
    assert main(["disparity", "--method", "nope"]) == 2
    assert "known presets" in capsys.readouterr().err
    assert main(["disparity", "only-left.png"]) == 2


def test_bad_input_is_one_line_and_exit_2_for_every_kind_of_file(tmp_path, capsys):
    # a RapnetError from any subcommand: "rapnet CMD: error: ..." on one line, no traceback
    (tmp_path / "rig.yaml").write_text("%YAML:1.0\nimage_width: 64\nK1: !!opencv-matrix\n   rows: 3\n   cols[: 3\n")
    (tmp_path / "l.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 40)
    for argv in (["disparity", str(tmp_path / "l.png"), str(tmp_path / "l.png"), "--method", "sad"],
                 ["roi", str(tmp_path / "l.png"), str(tmp_path / "l.png"), "--box", "1,1,4,4"],
                 ["disparity", "--method", str(tmp_path / "rig.yaml")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith(f"rapnet {argv[0]}: error: ") and "Traceback" not in err
