import pytest


@pytest.mark.slow
def test_rendered_bin_scene_end_to_end(tmp_path):
    """One bin_robot render (seed of its own): most half-visible bricks found, located within 1 cm."""
    from rapnet.bench.localisation import render_cache, score_scene, summarise
    from rapnet.io import load_calibration
    from rapnet.perception.config import load_perception_config
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.perception.truth import load_rendered_scene

    (d,) = render_cache(tmp_path / "r", 1, seed=4242)
    sc = load_rendered_scene(d)
    loc = BrickLocator(load_perception_config(), load_calibration(tmp_path / "r" / "rig.yaml"), "census-sgm")
    s = summarise(score_scene(sc, loc.locate(sc.left, sc.right).targets), 1.0, 1)
    assert s["recall"] >= 0.5, s
    assert s["median_position_error_mm"] is not None and s["median_position_error_mm"] < 10.0, s
