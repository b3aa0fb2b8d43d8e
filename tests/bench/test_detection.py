"""The detection bench on the bundled bin with an oracle detector."""

from __future__ import annotations

import shutil
from pathlib import Path

from rapnet.bench.detection import main, run
from rapnet.perception import registry
from rapnet.perception.evaluate import ground_truth
from rapnet.perception.types import Detection

SCENE = Path(__file__).resolve().parents[2] / "rapnet" / "data" / "bin_scene" / "000000"


class _Oracle:
    """The bundled scene's ground truth, shifted by ``dx`` pixels."""

    def __init__(self, dx: int = 0) -> None:
        self.dx = dx

    def detect(self, image, disparity=None):
        import dataclasses

        return [Detection(dataclasses.replace(g.box, x=g.box.x + self.dx), g.colour) for g in ground_truth(SCENE)]


def test_rows_and_table(tmp_path, monkeypatch, capsys):
    data = tmp_path / "bins" / "000000"
    data.mkdir(parents=True)
    for f in ("left.png", "masks.png", "objects.json"):
        shutil.copy(SCENE / f, data / f)
    monkeypatch.setitem(registry._REGISTRY, "oracle", _Oracle)
    monkeypatch.setitem(registry._REGISTRY, "oracle-far", lambda: _Oracle(dx=200))
    rows = run(["oracle", "oracle-far"], [str(tmp_path / "bins")])
    assert rows[0]["boxes"]["recall"] == 1.0 and rows[0]["boxes"]["precision"] == 1.0
    assert rows[1]["boxes"]["tp"] == 0
    assert main(["--detector", "oracle", "--data", str(tmp_path / "bins")]) == 0
    assert "| oracle | bins | 1 | 1.000 | 1.000 |" in capsys.readouterr().out
    assert main(["--detector", "nope", "--data", str(tmp_path / "bins")]) == 1
