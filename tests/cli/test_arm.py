"""`rapnet arm`: workspace, ik, fk, handeye, plan, emulate."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rapnet.arm.cell import load_transform
from rapnet.arm.handeye import write_pairs_csv
from rapnet.arm.kinematics import fk, load_arm
from rapnet.cli import main


def test_ik_prints_joints_and_fk_agrees(capsys):
    assert main(["arm", "ik", "250", "40", "20", "--yaw", "30"]) == 0
    out = capsys.readouterr().out
    deg = [float(w) for w in out.split("\n")[0].split()[3::2]]
    p, yaw = fk(load_arm(), np.radians(deg))
    assert p * 1000 == pytest.approx([250, 40, 20], abs=0.01) and math.degrees(yaw) == pytest.approx(30, abs=0.01)


def test_unreachable_and_out_of_limit_say_why(capsys):
    assert main(["arm", "ik", "500", "0", "0"]) == 2
    assert "reaches" in capsys.readouterr().err
    assert main(["arm", "fk", "10", "95", "40", "0"]) == 1   # FK is printed, but the pose breaks a limit
    assert "rear_arm would need 95.00 deg" in capsys.readouterr().err


def test_workspace_table_and_plot(tmp_path, capsys):
    out_png = tmp_path / "ws.png"
    assert main(["arm", "workspace", "--heights", "0,90", "--plot", str(out_png), "--check", "300"]) == 0
    out = capsys.readouterr().out
    assert "169.2..325.0" in out and "% of the tray reachable" in out and "bin small" in out
    assert "over 300 random in-limit poses" in out and "every pose found again" in out
    assert out_png.read_bytes()[:4] == b"\x89PNG"


def test_handeye_from_csv(tmp_path, capsys):
    rng = np.random.default_rng(0)
    base = rng.uniform([0.16, -0.1, 0.0], [0.31, 0.1, 0.09], (12, 3))
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [-1, 0, 0], [0, 0, -1]]
    T[:3, 3] = [0.25, 0.0, 0.5]
    Tinv = np.linalg.inv(T)
    cam = base @ Tinv[:3, :3].T + Tinv[:3, 3]
    cam[3] += 0.02                                     # one blunder
    write_pairs_csv(tmp_path / "pairs.csv", base, cam)
    assert main(["arm", "handeye", "--pairs", str(tmp_path / "pairs.csv"), "--out", str(tmp_path / "T.yaml"),
                 "--ransac", "2"]) == 0
    out = capsys.readouterr().out
    assert "11/12 pairs used" in out and "rejected" in out
    assert np.abs(load_transform(tmp_path / "T.yaml") - T).max() < 1e-6


def test_handeye_sim_writes_a_fit_the_cell_reads(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    from rapnet.arm.cell import load_cell

    out, cell = tmp_path / "T.yaml", tmp_path / "cell.yaml"
    rc = main(["arm", "handeye", "--sim", "--points", "8", "--size", "320x240", "--out", str(out),
               "--write-cell", str(cell), "--save-pairs", str(tmp_path / "pairs.csv"), "--check", "--max-mm", "4"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "against the simulated mount: rotation" in text and "pairs used, RMS" in text
    assert np.allclose(load_cell(cell).T_base_cam, load_transform(out))
    # the saved pairs refit to the same transform through --pairs
    assert main(["arm", "handeye", "--pairs", str(tmp_path / "pairs.csv"), "--out", str(tmp_path / "T2.yaml"),
                 "--ransac", "2"]) == 0
    assert np.abs(load_transform(tmp_path / "T2.yaml") - load_transform(out)).max() < 1e-4
    assert main(["arm", "handeye", "--sim", "--points", "5", "--out", str(out)]) != 0
    assert "at least 6" in capsys.readouterr().err


def test_plan_from_locate_json(tmp_path, capsys):
    recs = [{"id": 0, "class": "bright_red/2x4", "size": "2x4", "status": "ok", "reason": "",
             "centre_base_m": [0.25, 0.0, 0.02], "yaw_base_deg": 30.0, "top_height": 0.02, "visible_fraction": 1.0},
            {"id": 1, "class": "lime/2x2", "size": "2x2", "status": "ok", "reason": "",
             "centre_base_m": [0.16, 0.0, 0.0], "yaw_base_deg": 0.0, "top_height": 0.0, "visible_fraction": 0.9},
            {"id": 2, "class": "tan/?", "size": None, "status": "cut_by_border", "reason": "leaves the image",
             "centre_base_m": None, "yaw_base_deg": None, "top_height": None, "visible_fraction": 0.5}]
    (tmp_path / "t.json").write_text(json.dumps(recs))
    assert main(["arm", "plan", "--targets", str(tmp_path / "t.json")]) == 0
    out = capsys.readouterr().out
    assert "1 pick(s) planned" in out and "-> bin large" in out
    assert "refused #1 lime/2x2" in out and "not located #2 tan/?: cut_by_border" in out
    assert main(["arm", "plan", "--targets", str(tmp_path / "t.json"), "--strict"]) == 2
    (tmp_path / "bad.json").write_text("{")
    assert main(["arm", "plan", "--targets", str(tmp_path / "bad.json")]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_emulate_runs_and_stops(capsys):
    assert main(["arm", "emulate", "--seconds", "0.1"]) == 0
    assert "Dobot emulator on /dev/" in capsys.readouterr().out
