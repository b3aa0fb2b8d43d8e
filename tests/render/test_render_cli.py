"""`rapnet render` end to end on tiny images."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from rapnet.cli import main
from rapnet.io import open_dataset


def test_render_command_writes_a_readable_set(tmp_path, capsys):
    out = tmp_path / "set"
    rc = main(["render", "--family", "rooms", "--count", "2", "--out", str(out), "--seed", "4", "--size", "160x120",
               "--no-progress", "--lean"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "2 rendered" in text and "pairs/min" in text
    for stage in ("scene", "physics", "upload", "colour+depth", "ids", "post", "write"):
        assert stage in text
    samples = open_dataset(out)
    assert len(samples) == 2 and samples[0].left.shape == (120, 160, 3)
    assert not (out / "000000" / "depth.pfm").exists()
    rc = main(["render", "--family", "rooms", "--count", "2", "--out", str(out), "--seed", "4", "--size", "160x120",
               "--no-progress", "--lean"])
    assert rc == 0 and "0 rendered, 2 already there" in capsys.readouterr().out


def test_render_command_errors(tmp_path, capsys):
    assert main(["render", "--count", "0", "--out", str(tmp_path / "a")]) == 2
    assert "count must be at least 1" in capsys.readouterr().err
    (tmp_path / "rig.yaml").write_text("%YAML:1.0\nimage_width: 64\n")
    assert main(["render", "--count", "1", "--rig", str(tmp_path / "rig.yaml"), "--out", str(tmp_path / "b")]) == 2
    assert "missing" in capsys.readouterr().err
    assert main(["render", "--count", "1", "--size", "64x64", "--out", str(tmp_path / "c")]) == 2
    assert "aspect ratio" in capsys.readouterr().err
