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
