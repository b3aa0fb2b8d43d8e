"""The training recipes read the folders README.md's "Training data" commands write."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rapnet.cli.train import TRAIN_CONFIG_DIR
from rapnet.train.config import load_config

REPO = Path(__file__).resolve().parents[2]
RECIPES = sorted(TRAIN_CONFIG_DIR.glob("*.yaml"))


def _written_by_readme() -> set[str]:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("## Training data", 1)[1].split("\n## ", 1)[0]
    renders = re.findall(r"rapnet render .*?--out (\S+)", section)
    procedural = re.findall(r"write_procedural_dataset as w; w\('([^']+)'", section)
    return set(renders) | set(procedural)


def test_readme_writes_the_training_data():
    assert {"data/render/flying", "data/render/rooms", "data/render/bin", "data/procedural",
            "data/proclib"} <= _written_by_readme()


@pytest.mark.parametrize("path", RECIPES, ids=lambda p: p.stem)
def test_recipe_reads_what_the_readme_writes(path):
    cfg = load_config(path)
    written = _written_by_readme()
    for folder in cfg.data.train + cfg.val.rendered:
        assert not Path(folder).is_absolute() and folder in written, (path.name, folder)
    for folder in cfg.val.datasets:  # the development set, where the README says it is
        assert folder.startswith("../shared/data/stereo/"), (path.name, folder)


def test_detector_recipe_reads_what_the_readme_writes():
    import yaml

    for path in sorted((TRAIN_CONFIG_DIR.parent / "detector").glob("*.yaml")):
        data = yaml.safe_load(path.read_text())["data"]
        written = _written_by_readme()
        assert data and all(not Path(d).is_absolute() and d in written for d in data), (path.name, data)
