import pytest


@pytest.mark.slow
def test_rendered_bin_scenes_end_to_end(tmp_path):
    """Three bin_robot renders (a seed of their own, not tuned on): thresholds at today's level.

    Measured when set (census-sgm detection and ROI): recall 0.43 (scene 0: 0.0, its tray
    is not found on a near-textureless table), precision 0.56, median position error
    2.7 mm.
    """
    from rapnet.bench.localisation import render_cache, score_scene, summarise
    from rapnet.io import load_calibration
    from rapnet.perception.config import load_perception_config
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.perception.truth import load_rendered_scene

    dirs = render_cache(tmp_path / "r", 3, seed=4242)
    loc = BrickLocator(load_perception_config(), load_calibration(tmp_path / "r" / "rig.yaml"), "census-sgm")
    rows = []
    for d in dirs:
        sc = load_rendered_scene(d)
        rows += score_scene(sc, loc.locate(sc.left, sc.right).targets)
    s = summarise(rows, 1.0, len(dirs))
    assert s["recall"] >= 0.33, s
    assert s["precision"] >= 0.45, s
    assert s["median_position_error_mm"] is not None and s["median_position_error_mm"] < 4.0, s


@pytest.mark.slow
def test_sim_cell_capture_end_to_end():
    """One SimCell capture (seed of its own), scored in the base frame against sim.truth().

    The locator knows the cell's tray (floor plane and region), as in the pick loop.
    Measured when set: recall 0.625, precision 1.0, class accuracy 1.0, median base-frame
    position error 2.0 mm (with the floor estimated from the disparity: recall 0.875,
    precision 0.78, 3.1 mm; the two bricks lost sit at the ``min_height_mm`` borderline,
    which the estimated floor, 0.4 mm low, passed). With ``recheck_height_mm`` 2 mm (the
    ROI recheck of blobs the detection disparity puts on the floor): recall 1.0, precision
    0.89 (the extra claim: a red brick's shaded side face, read as a dark red 1x4).
    """
    from rapnet.bench.localisation import run_cell

    s = run_cell(["census-sgm"], count=1, seed=4242, progress=False)["summary"]["census-sgm"]
    assert s["bricks_counted"] >= 4, s
    assert s["recall"] >= 0.6, s
    assert s["precision"] >= 0.85, s
    assert s["class_accuracy"] >= 0.75, s
    assert s["median_position_error_mm"] is not None and s["median_position_error_mm"] < 3.0, s
