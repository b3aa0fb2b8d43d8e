import json

import numpy as np
import pytest

from rapnet.calib.rectify import CvRectifier, RectificationMaps
from rapnet.calib.report import build_report, coverage, plot_report, save_report_json


def test_coverage_exact():
    pts = [np.array([[1.0, 1.0], [99.0, 1.0]]), np.array([[1.0, 79.0], [2.0, 2.0]])]
    frac, counts = coverage(pts, (100, 80), (4, 2))
    assert frac == pytest.approx(3 / 8)
    assert counts[0, 0] == 2 and counts[0, 3] == 1 and counts[1, 0] == 1 and counts.sum() == 4


def test_report_contents(result, rig, tmp_path):
    rep = build_report(result)
    assert rep.n_views == 10 and len(rep.views) == 10
    assert rep.baseline_m == pytest.approx(0.06, rel=0.01)
    assert rep.epipolar_rms_px < 0.3 and 0 < rep.coverage_left <= 1
    assert rep.rotation_deg == pytest.approx(np.degrees(np.linalg.norm([0.006, -0.02, 0.004])), abs=0.1)
    text = rep.format_table()
    assert "view009" in text and f"baseline              {rep.baseline_m * 1000:.2f} mm" in text
    assert any("views" in a for a in rep.advice)  # 10 views: advice to take more
    save_report_json(tmp_path / "r.json", rep)
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["views"][0]["name"] == "view000" and data["focal_px"] == pytest.approx(rep.focal_px)


def test_report_marks_outliers(result):
    res = type(result)(**{**result.__dict__, "outliers": ["view002"], "skipped": {"view010": "board not found in left"}})
    rep = build_report(res)
    text = rep.format_table()
    assert "OUTLIER" in text and "skipped: board not found in left" in text
    assert any("--drop-outliers" in a for a in rep.advice)


def test_plot(result, views, tmp_path):
    rect = CvRectifier(RectificationMaps.from_calibration(result.calib)).rectify_images(views.left[0], views.right[0])
    plot_report(tmp_path / "r.png", result, rect)
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"
    assert not list(tmp_path.glob(".*tmp*"))
