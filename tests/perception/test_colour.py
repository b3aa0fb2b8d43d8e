import cv2
import numpy as np
import pytest

from rapnet.errors import ConfigError
from rapnet.perception.colour import classify_pixels, palette_gains, to_lab
from rapnet.perception.config import PerceptionConfig, load_perception_config


def _model_colours(models):
    """The models' means as BGR (0..255)."""
    lab = np.array([[m.mean for m in models]], np.float32)
    return cv2.cvtColor(lab, cv2.COLOR_Lab2BGR)[0].astype(np.float64) * 255


def _nearest(models, bgr):
    lab = to_lab((np.clip(bgr, 0, 255) / 255).astype(np.float32)[None])
    labels, _ = classify_pixels(lab, models, np.inf)
    return [models[i].name for i in labels[0]]


def test_palette_gains_recover_a_cameras_exposure_and_white_balance():
    models = list(load_perception_config().colours)
    picked = [m.name for m in models][::2]          # ten of the twenty plastics
    truth = _model_colours([m for m in models if m.name in picked])
    gains = np.array([0.8, 1.1, 1.25])               # B, G, R: a warm white balance, a bright exposure
    seen = truth * gains
    assert _nearest(models, seen) != picked          # as the camera gives them, some plastics pass for others
    est = palette_gains(seen, models)
    assert np.allclose(est, gains, rtol=0.04)
    assert _nearest(models, seen / est) == picked


def test_an_object_of_no_plastic_does_not_pull_the_gains():
    models = list(load_perception_config().colours)
    gains = np.array([1.2, 0.9, 0.85])
    seen = _model_colours(models[:8]) * gains
    odd = np.array([[255.0, 0.0, 255.0], [0.0, 255.0, 0.0]])  # a magenta and a green no brick has
    assert np.allclose(palette_gains(np.vstack([seen, odd]), models), gains, rtol=0.04)


def test_too_few_objects_leave_the_gains_at_one():
    models = list(load_perception_config().colours)
    seen = _model_colours(models[:2]) * 1.2
    assert np.array_equal(palette_gains(seen, models), np.ones(3))
    assert np.array_equal(palette_gains(np.zeros((0, 3)), models), np.ones(3))


def test_balance_prior_must_be_positive_or_off():
    assert PerceptionConfig(balance_prior=None).balance_prior is None
    with pytest.raises(ConfigError, match="balance_prior"):
        PerceptionConfig(balance_prior=0.0)


def _grey_models():
    """Two greys 20 L* apart whose Gaussians put the boundary half way (L 70)."""
    from rapnet.perception.colour import ColourModel

    cov = tuple(map(tuple, np.diag([30.0, 4.0, 4.0])))
    return [ColourModel("dark", (60.0, 0.0, 0.0), cov), ColourModel("light", (80.0, 0.0, 0.0), cov)]


def _grey_samples(n=400, seed=0):
    """Labelled greys: 'dark' up to L 75 (a light that brightens it), 'light' from L 76."""
    rng = np.random.default_rng(seed)
    L = np.concatenate([rng.uniform(52, 75, n), rng.uniform(76, 90, n)])
    lab = np.stack([L, rng.normal(0, 0.5, 2 * n), rng.normal(0, 0.5, 2 * n)], axis=1).astype(np.float32)
    return lab, ["dark"] * n + ["light"] * n


def test_a_colour_classifier_learns_the_boundary_the_gaussians_miss():
    """The nearest Gaussian names a brightly lit dark grey (L 73) light; a classifier fitted on
    labelled colours learns the boundary near L 75.5, and with it in the config the pipeline's
    naming follows it, while a colour far from every model stays of no colour."""
    from rapnet.perception.colour import fit_colour_classifier
    from rapnet.perception.detect import nearest_colour

    models = _grey_models()
    lab, names = _grey_samples()
    clf = fit_colour_classifier(lab, names, epochs=300, names=("dark", "light"))
    probe = np.array([[73.0, 0.0, 0.0], [66.0, 0.0, 0.0], [85.0, 0.0, 0.0]], np.float32)
    assert [models[i].name for i in classify_pixels(probe[None], models, np.inf)[0][0]] == ["light", "dark", "light"]
    assert [clf.names[i] for i in clf.probabilities(probe).argmax(axis=1)] == ["dark", "dark", "light"]
    plain = PerceptionConfig(colours=tuple(models))
    with_clf = PerceptionConfig(colours=tuple(models), colour_classifier=clf)
    assert nearest_colour(probe[0], plain)[0] == "light"
    name, score = nearest_colour(probe[0], with_clf)
    assert name == "dark" and 0.5 < score <= 1.0
    assert nearest_colour(np.array([70.0, 60.0, 0.0], np.float32), with_clf) is None  # a red: no grey


def test_a_colour_classifier_round_trips_and_a_broken_one_is_a_clear_error(tmp_path):
    """Saved beside its config and read back: the same probabilities. A truncated file, or one whose
    colours are not the config's, is a ConfigError that says what to do."""
    from rapnet.perception.colour import ColourClassifier, fit_colour_classifier
    from rapnet.perception.config import save_perception_config

    models = _grey_models()
    lab, names = _grey_samples(100)
    clf = fit_colour_classifier(lab, names, epochs=50, names=("dark", "light"))
    save_perception_config(tmp_path / "greys.yaml", PerceptionConfig(colours=tuple(models), colour_classifier=clf))
    assert (tmp_path / "greys.colour.npz").is_file()
    back = load_perception_config(tmp_path / "greys.yaml")
    assert back.colour_classifier.names == ("dark", "light")
    assert np.allclose(back.colour_classifier.probabilities(lab[:20]), clf.probabilities(lab[:20]), atol=1e-6)
    data = (tmp_path / "greys.colour.npz").read_bytes()
    (tmp_path / "greys.colour.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ConfigError, match="unreadable.*refit"):
        load_perception_config(tmp_path / "greys.yaml")
    with pytest.raises(ConfigError, match="not the colour models"):
        PerceptionConfig(colours=tuple(models[:1]), colour_classifier=clf)
    with pytest.raises(ConfigError, match="do not chain"):
        ColourClassifier(("dark", "light"), clf.mean, clf.std, clf.layers[:2])


@pytest.mark.slow
def test_a_colour_classifier_is_fitted_to_labelled_renders(tmp_path):
    """`fit_classifier` on two bin renders: one output per colour model, the models kept, and it
    names the faces it learnt from (a misalignment of colours and labels would not)."""
    from rapnet.bench.localisation import render_cache
    from rapnet.perception.fit import collect_face_colours, fit_classifier

    dirs = render_cache(tmp_path / "r", 2, seed=5151)
    base = load_perception_config()
    lab, side, clipped, names = collect_face_colours(dirs, base)
    assert len(names) == len(lab) == len(side) == len(clipped) >= 20 and clipped.dtype == bool
    cfg = fit_classifier(dirs, base, epochs=400)
    assert sorted(cfg.colour_classifier.names) == sorted(base.colour_names)
    assert cfg.colours == base.colours and cfg.notes["classifier_faces"] == len(names)
    assert cfg.notes["classifier_train_accuracy"] >= 0.9
    assert cfg.colour_classifier.inputs == ("top", "side", "clip")


@pytest.mark.slow
def test_the_classifier_also_learns_the_bricks_as_the_pipeline_locates_them(tmp_path):
    """`collect_located_colours` on two bin renders: each located target that lies on one labelled
    brick gives that brick's colour to what the pipeline reads of it; the fit takes them beside the
    true faces; a sample folder without its rig is a clear error."""
    import shutil

    from rapnet.bench.localisation import render_cache
    from rapnet.errors import DatasetError
    from rapnet.perception.fit import collect_face_colours, collect_located_colours, fit_classifier
    from rapnet.perception.truth import brick_truths, load_rendered_scene

    dirs = render_cache(tmp_path / "r", 2, seed=5152)
    base = load_perception_config()
    top, side, clipped, names = collect_located_colours(dirs, base, "sad")
    in_scenes = {b.colour for d in dirs for b in brick_truths(load_rendered_scene(d))}
    assert len(names) == len(top) == len(side) == len(clipped) >= 10 and set(names) <= in_scenes
    faces = collect_face_colours(dirs, base)[3]
    # most located tops are their brick's colour under the frame's gains, as the true faces are
    clf = base.colour_classifier
    named = [clf.names[i] for i in clf.probabilities(top, side, clipped).argmax(axis=1)]
    assert np.mean([a == b for a, b in zip(named, names)]) > 0.6
    cfg = fit_classifier(dirs, base, epochs=100, located="sad")
    assert cfg.notes["classifier_faces"] == len(faces)
    assert cfg.notes["classifier_located_targets"] == len(names) and cfg.notes["classifier_located_with"] == "sad"
    lone = tmp_path / "lone"
    shutil.copytree(dirs[0], lone / dirs[0].name)
    with pytest.raises(DatasetError, match="no rig calibration.*--rig"):
        collect_located_colours([lone / dirs[0].name], base, "sad")


def test_unary_top_and_crop_model_flips_must_be_switches():
    assert PerceptionConfig().unary_top is True and PerceptionConfig(unary_top=False).unary_top is False
    with pytest.raises(ConfigError, match="unary_top"):
        PerceptionConfig(unary_top="yes")
    assert PerceptionConfig().crop_model_flips is False and load_perception_config().crop_model_flips is True
    with pytest.raises(ConfigError, match="crop_model_flips"):
        PerceptionConfig(crop_model_flips=1)


def test_balanced_lab_divides_the_gains_out_of_an_image_or_a_list_of_colours():
    from rapnet.perception.colour import balanced_lab, to_lab

    img = np.random.default_rng(3).integers(0, 256, (4, 5, 3), dtype=np.uint8)
    assert np.allclose(balanced_lab(img, np.ones(3)), to_lab(img), atol=1e-4)
    gains = np.array([1.25, 1.0, 0.8])
    lit = np.clip(img * gains, 0, 255)
    colours = balanced_lab(lit.reshape(-1, 3), gains)
    assert colours.shape == (20, 3)
    keep = np.all(img * gains <= 255, axis=-1).reshape(-1)   # not clipped by the camera
    assert np.allclose(colours[keep], to_lab(img).reshape(-1, 3)[keep], atol=1e-3)


def _ambiguous_tops(n=300, seed=0):
    """Three plastics: 'a' and 'b' share their top colours and differ on their sides; 'b' and 'c'
    share tops and sides and differ in which channels the sensor clipped on the top."""
    rng = np.random.default_rng(seed)
    top = np.stack([rng.normal(75, 2, 3 * n), rng.normal(10, 2, 3 * n), rng.normal(60, 2, 3 * n)], 1)
    side = np.concatenate([np.stack([rng.normal(55, 2, n), rng.normal(35, 2, n), rng.normal(50, 2, n)], 1),
                           np.stack([rng.normal(60, 2, 2 * n), rng.normal(0, 2, 2 * n), rng.normal(55, 2, 2 * n)], 1)])
    clipped = np.zeros((3 * n, 3), bool)
    clipped[2 * n:, 2] = True
    return top.astype(np.float32), side.astype(np.float32), clipped, ["a"] * n + ["b"] * n + ["c"] * n


def test_a_classifier_reads_the_sides_and_the_clipped_channels_where_the_top_alone_cannot_tell():
    """Tops of three plastics alike: fitted on the top alone the classifier can only guess, with the
    sides it tells 'a' from the others, with the clipped channels too all three; and the inputs
    it was fitted on are the ones it reads back from its file."""
    from rapnet.perception.colour import ColourClassifier, fit_colour_classifier

    top, side, clipped, names = _ambiguous_tops()
    truth = np.array(names)
    test_top, test_side, test_clipped, _ = _ambiguous_tops(seed=1)
    acc = lambda clf, *x: float(np.mean(np.array(clf.names)[clf.probabilities(test_top, *x).argmax(axis=1)] == truth))
    alone = fit_colour_classifier(top, names, epochs=300)
    with_side = fit_colour_classifier(top, names, epochs=300, side=side)
    both = fit_colour_classifier(top, names, epochs=300, side=side, clipped=clipped)
    assert alone.inputs == ("top",) and with_side.inputs == ("top", "side") and both.inputs == ("top", "side", "clip")
    assert acc(alone) < 0.5
    assert 0.6 < acc(with_side, test_side, test_clipped) < 0.75   # 'a' right, 'b' and 'c' a guess
    assert acc(both, test_side, test_clipped) > 0.98


def test_a_classifier_file_keeps_its_inputs_and_an_old_file_reads_the_top_alone(tmp_path):
    from rapnet.perception.colour import ColourClassifier, fit_colour_classifier

    top, side, clipped, names = _ambiguous_tops(n=40)
    both = fit_colour_classifier(top, names, epochs=50, side=side, clipped=clipped)
    both.save(tmp_path / "c.npz")
    back = ColourClassifier.load(tmp_path / "c.npz")
    assert back.inputs == both.inputs
    assert np.allclose(back.probabilities(top, side, clipped), both.probabilities(top, side, clipped), atol=1e-6)
    alone = fit_colour_classifier(top, names, epochs=50)
    arrays = {"names": np.array(alone.names), "mean": alone.mean, "std": alone.std}   # written before inputs existed
    for i, (W, b) in enumerate(alone.layers):
        arrays[f"W{i}"], arrays[f"b{i}"] = W, b
    np.savez(tmp_path / "old.npz", **arrays)
    assert ColourClassifier.load(tmp_path / "old.npz").inputs == ("top",)
    with pytest.raises(ConfigError, match="inputs"):
        ColourClassifier(both.names, both.mean, both.std, both.layers, ("side", "top", "clip"))
    with pytest.raises(ConfigError, match="do not chain from 12 features"):
        ColourClassifier(both.names, both.mean[:12], both.std[:12], both.layers, ("top", "side"))
