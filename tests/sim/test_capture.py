"""Labelled captures of the simulated cell read back as the perception tools read rendered samples."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import json

import numpy as np
import pytest

from rapnet.errors import ConfigError
from rapnet.io import load_calibration
from rapnet.perception.truth import brick_truths, load_rendered_scene
from rapnet.sim import SimCell
from rapnet.sim.capture import write_cell_samples


@pytest.fixture(scope="module")
def captures(tmp_path_factory):
    out = tmp_path_factory.mktemp("cells")
    return out, write_cell_samples(out, seed=11, count=2, progress=False)


def test_a_capture_reads_back_as_a_labelled_sample_of_the_cell_it_shows(captures):
    out, dirs = captures
    assert [d.name for d in dirs] == ["000000", "000001"]
    calib = load_calibration(out / "rig.yaml")
    for d, seed in zip(dirs, (11, 12)):
        sc = load_rendered_scene(d)
        assert json.loads((d / "meta.json").read_text())["seed"] == seed
        assert sc.rig.focal_px == pytest.approx(calib.focal_px) and sc.rig.baseline_m == pytest.approx(calib.baseline_m)
        with SimCell(seed=seed) as sim:
            in_tray = {o.id: o for o in sim.truth() if o.size is not None and o.region == "tray"}
            again = sim.capture()
        truths = brick_truths(sc)
        assert {b.id for b in truths} == set(in_tray)
        for b in truths:
            assert (b.colour, b.size) == (in_tray[b.id].colour, in_tray[b.id].size)
            if b.visible_fraction > 0.5:  # the mask shows the brick where its top face projects
                centre = np.round(b.polygon_px.mean(axis=0)).astype(int)
                assert sc.masks[centre[1], centre[0]] == b.id
        # the views are the cell's camera images (fresh sensor noise each frame, nothing else)
        assert np.abs(sc.left.astype(int) - again.left.astype(int)).mean() < 3.0


def test_captures_already_written_are_kept_and_other_seeds_are_refused(captures):
    out, dirs = captures
    stamp = (dirs[0] / "left.png").stat().st_mtime_ns
    assert write_cell_samples(out, seed=11, count=2, progress=False) == dirs
    assert (dirs[0] / "left.png").stat().st_mtime_ns == stamp
    with pytest.raises(ConfigError, match="seed 11, not 40"):
        write_cell_samples(out, seed=40, count=1, progress=False)
    with pytest.raises(ConfigError, match="--count"):
        write_cell_samples(out, seed=11, count=0, progress=False)
    with pytest.raises(ConfigError, match="a file, not a folder"):
        write_cell_samples(dirs[0] / "meta.json", seed=11, count=1, progress=False)


def test_the_colour_classifier_fits_on_cell_captures(captures):
    from rapnet.perception.config import load_perception_config
    from rapnet.perception.fit import collect_face_colours

    _, dirs = captures
    top, side, clipped, names = collect_face_colours(dirs, load_perception_config())
    faces = sorted(b.colour for d in dirs for b in brick_truths(load_rendered_scene(d)) if b.visible_fraction >= 0.5)
    assert len(top) == len(side) == len(clipped) == len(names) >= 0.8 * len(faces) > 0
    assert set(names) <= set(faces)
