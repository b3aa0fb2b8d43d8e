import math

import numpy as np

from rapnet.perception.detect import ColourShapeDetector
from rapnet.perception.geometry import Floor, Rig, find_floor
from rapnet.perception.pipeline import BrickLocator
from rapnet.perception.types import Status
from rapnet.types import StereoCalibration

from .conftest import B, F, config_for, synthetic_scene

RED, BLUE = (20, 20, 200), (200, 60, 10)


def _floor(disp):
    f = find_floor(disp, Rig(F, B, 159.5, 119.5))
    assert f is not None
    return f


def test_detects_colour_and_box():
    img, disp, masks = synthetic_scene([(RED, (0.02, 0.0), 0.0318, 0.0158, 0.4, 0.0096),
                                        (BLUE, (-0.03, 0.02), 0.0158, 0.0078, -0.2, 0.0096)])
    cfg = config_for({"bright_red": RED, "bright_blue": BLUE})
    dets = ColourShapeDetector(cfg, _floor(disp)).detect(img, disp)
    assert sorted(d.colour for d in dets) == ["bright_blue", "bright_red"]
    for d in dets:
        k = 1 if d.colour == "bright_red" else 2
        iou = (d.mask & (masks == k)).sum() / (d.mask | (masks == k)).sum()
        assert iou > 0.8


def test_unknown_colour_is_flagged():
    img, disp, masks = synthetic_scene([((20, 200, 20), (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0096)])
    dets = ColourShapeDetector(config_for({"bright_red": RED}), _floor(disp)).detect(img, disp)
    assert len(dets) == 1 and dets[0].status == Status.UNKNOWN_COLOUR and "colour" in dets[0].reason


def test_touching_same_colour_bricks_at_two_heights_are_split():
    # a 2x4 lying on the floor and a 1x2 on top of it (one colour, 9.6 mm higher)
    img, disp, masks = synthetic_scene([(RED, (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0096),
                                        (RED, (0.006, 0.0), 0.0158, 0.0078, 0.0, 0.0192)])
    dets = ColourShapeDetector(config_for({"bright_red": RED}), _floor(disp)).detect(img, disp)
    assert len(dets) == 2


def test_empty_tray_gives_no_targets():
    img, disp, _ = synthetic_scene([])
    dets = ColourShapeDetector(config_for({"bright_red": RED}), _floor(disp)).detect(img, disp)
    assert dets == []


def test_locator_without_rectification_gives_status_not_positions():
    img, disp, _ = synthetic_scene([(RED, (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0096)])
    c = StereoCalibration.ideal(320, 240, 70.0, 0.06)
    raw = StereoCalibration(c.K1, c.D1, c.K2, c.D2, c.R, c.T, c.image_size)  # no R1, P1 ...
    loc = BrickLocator(config_for({"bright_red": RED}), raw, "sad")
    res = loc.locate(img, img)
    assert res.targets and all(t.status == Status.NO_CALIBRATION and t.centre_cam_m is None for t in res.targets)
    assert "rectif" in res.targets[0].reason


def test_locator_end_to_end_on_a_synthetic_pair():
    # the right view of a fronto-parallel scene: each pixel shifted by its disparity
    bricks = [(RED, (0.01, 0.0), 0.0318, 0.0158, math.radians(30), 0.0096)]
    img, disp, masks = synthetic_scene(bricks)
    rng = np.random.default_rng(1)
    tex = rng.integers(-25, 25, img.shape[:2] + (1,))
    img = np.clip(img.astype(int) + tex, 0, 255).astype(np.uint8)
    H, W = disp.shape
    xs = np.arange(W)[None, :] - disp  # x_right = x_left - d: sample the left image forwards
    right = np.zeros_like(img)
    for y in range(H):
        order = np.argsort(disp[y])  # nearer pixels (larger d) painted last
        xr = np.round(xs[y, order]).astype(int)
        ok = (xr >= 0) & (xr < W)
        right[y, xr[ok]] = img[y, order[ok]]
    calib = StereoCalibration.ideal(W, H, 2 * math.degrees(math.atan(W / 2 / F)), B)
    loc = BrickLocator(config_for({"bright_red": RED}), calib, "sad")
    res = loc.locate(img, right)
    ok = [t for t in res.targets if t.ok]
    assert len(ok) == 1 and ok[0].detection.size == "2x4"
    assert abs(ok[0].centre_cam_m[2] - (0.4 - 0.0096)) < 0.004
