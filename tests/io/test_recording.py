import numpy as np
import pytest

from rapnet.io.recording import Recorder, open_recorder

rr = pytest.importorskip("rerun")


def test_recording_holds_every_stream(tmp_path):
    path = tmp_path / "sub" / "run.rrd"
    rec = Recorder(path)
    for step in range(3):
        rec.set_step(step, time_s=0.5 * step)
        rec.log_camera(np.full((24, 32, 3), 40 * step, np.uint8), np.eye(4), 30.0, (16.0, 12.0),
                       disparity=np.full((24, 32), 4.0, np.float32), baseline_m=0.06)
        rec.log_targets(np.array([[0.2, 0.0, 0.02]]), ["bright_red/2x4"])
        rec.log_arm(np.radians([0, 30, 30, 0]), np.array([0.25, 0.0, 0.1]), ["base", "rear_arm", "forearm", "wrist"])
    rec.log_text("picked 1")
    rec.close()
    data = path.read_bytes()
    assert data[:4] == b"RRF2"                       # Rerun's file magic
    for entity in (b"world/cam/left", b"world/cam/depth", b"world/targets", b"arm/joints/forearm", b"world/arm/tool"):
        assert entity in data


def test_no_path_no_recorder():
    assert open_recorder(None) is None
