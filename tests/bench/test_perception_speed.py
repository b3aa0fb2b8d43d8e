import os

os.environ.setdefault("MUJOCO_GL", "egl")

from rapnet.bench.perception_speed import main, perception_speed


def test_stage_times_per_frame(tmp_path, capsys):
    res = perception_speed(["sad"], targets=3, frames=2)
    r = res["methods"]["sad"]
    assert 1 <= r["tracked_targets"] <= 3 and r["located_per_frame"] >= 1
    assert r["total_ms"] >= r["track_ms"] > 0 and r["roi_stereo_ms"] > 0 and r["detect_ms_first_frame"] > 0
    assert main(["--method", "sad", "--targets", "2", "--frames", "1", "--json", str(tmp_path / "p.json")]) == 0
    assert "roi stereo" in capsys.readouterr().out and (tmp_path / "p.json").is_file()
