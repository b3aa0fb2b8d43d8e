"""``rapnet track`` on a synthetic sequence with a registered colour-threshold detector."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from rapnet.cli import main
from rapnet.perception import registry
from rapnet.perception.types import Detection
from rapnet.roi import Box


class RedBlobs:
    def detect(self, image, disparity=None):
        m = ((image[..., 2] > 200) & (image[..., 1] < 60)).astype(np.uint8)
        _, _, st, _ = cv2.connectedComponentsWithStats(m)
        return [Detection(Box(*map(int, s[:4])), "red") for s in st[1:] if s[4] >= 20]


@pytest.fixture
def frames(tmp_path):
    rng = np.random.default_rng(0)
    bg = np.repeat(rng.integers(40, 160, (96, 128, 1), np.uint8), 3, axis=2)
    paths = []
    for k in range(6):
        im = bg.copy()
        im[20 + k:34 + k, 30 + 2 * k:48 + 2 * k] = (0, 0, 255)
        p = tmp_path / f"f{k:02d}.png"
        cv2.imwrite(str(p), im)
        paths.append(p)
    return paths


def test_track_cli(tmp_path, frames, monkeypatch, capsys):
    monkeypatch.setitem(registry._REGISTRY, "redblobs", RedBlobs)
    out = tmp_path / "t.jsonl"
    rc = main(["track", "--images", str(tmp_path / "f*.png"), "--detector", "redblobs", "--redetect-every", "3",
               "--out", str(out), "--overlay", str(tmp_path / "ov"), "--no-progress"])
    assert rc == 0
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(rows) == 6 and all(len(r["targets"]) == 1 and r["targets"][0]["id"] == 1 for r in rows)
    last = rows[-1]["targets"][0]
    assert abs(last["box"][0] - 40) <= 3 and abs(last["box"][1] - 25) <= 3 and last["status"] == "ok"
    assert rows[3]["timings"]["redetect_reason"] == "scheduled"
    assert len(list((tmp_path / "ov").glob("*.png"))) == 6
    assert "6 frames" in capsys.readouterr().out


def test_track_cli_errors(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(registry._REGISTRY, "redblobs", RedBlobs)
    assert main(["track", "--images", str(tmp_path / "none*.png"), "--detector", "redblobs",
                 "--out", str(tmp_path / "t.jsonl")]) == 2
    assert "no images match" in capsys.readouterr().err
    assert main(["track", "--images", "x.png", "--detector", "nope", "--out", str(tmp_path / "t.jsonl")]) == 2
    assert "unknown detector 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "t.jsonl").exists()
