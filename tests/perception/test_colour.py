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
    lab, names = collect_face_colours(dirs, base)
    assert len(names) == len(lab) >= 20
    cfg = fit_classifier(dirs, base, epochs=400)
    assert sorted(cfg.colour_classifier.names) == sorted(base.colour_names)
    assert cfg.colours == base.colours and cfg.notes["classifier_faces"] == len(names)
    assert cfg.notes["classifier_train_accuracy"] >= 0.9


def test_unary_top_must_be_a_switch():
    assert PerceptionConfig().unary_top is True and PerceptionConfig(unary_top=False).unary_top is False
    with pytest.raises(ConfigError, match="unary_top"):
        PerceptionConfig(unary_top="yes")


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
