import json

import numpy as np
import pytest

from rapnet.cli import main
from rapnet.perception.config import load_perception_config, save_perception_config
from rapnet.perception.pipeline import load_transform
from rapnet.errors import ConfigError, FormatError


def test_locate_bundled_scene_json_and_png(tmp_path):
    out, png = tmp_path / "t.json", tmp_path / "t.png"
    T = tmp_path / "T.yaml"
    T.write_text("T_base_cam: [[0, -1, 0, 0.2], [-1, 0, 0, 0.0], [0, 0, -1, 0.5], [0, 0, 0, 1]]\n")
    assert main(["locate", "--method", "sad", "--json", str(out), "--png", str(png), "--T-base-cam", str(T)]) == 0
    recs = json.loads(out.read_text())
    assert recs and png.stat().st_size > 1000
    keys = {"id", "class", "colour", "size", "status", "reason", "box", "centre_cam_m", "centre_base_m", "yaw_deg",
            "footprint_mm", "sigma_mm", "top_height"}
    assert keys <= set(recs[0])
    ok = [r for r in recs if r["status"] == "ok"]
    assert ok and all(r["centre_base_m"] is not None for r in ok)
    assert 0.37 < float(np.median([r["centre_cam_m"][2] for r in ok])) < 0.43  # the tray floor lies ~0.41 m away
    assert all(r["centre_cam_m"] is None for r in recs if r["status"] != "ok")


def test_locate_needs_both_images(capsys):
    assert main(["locate", "only_left.png"]) == 2
    assert "both" in capsys.readouterr().err


def test_transform_file_checks(tmp_path):
    bad = tmp_path / "T.json"
    bad.write_text(json.dumps([[1, 0, 0], [0, 1, 0]]))
    with pytest.raises(FormatError, match="4x4"):
        load_transform(bad)
    skew = tmp_path / "S.json"
    skew.write_text(json.dumps({"T_base_cam": (2 * np.eye(4)).tolist()}))
    with pytest.raises(FormatError, match="rigid"):
        load_transform(skew)


def test_config_round_trip_and_bad_values(tmp_path):
    cfg = load_perception_config()
    p = tmp_path / "b.yaml"
    save_perception_config(p, cfg)
    again = load_perception_config(p)
    assert again.colour_names == cfg.colour_names and again.z_range_m == cfg.z_range_m
    p.write_text(p.read_text().replace("min_height_mm: 4.5", "min_height_mm: -1"))
    with pytest.raises(ConfigError, match="min_height_mm"):
        load_perception_config(p)
