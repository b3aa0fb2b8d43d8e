"""The annotated picture: targets, and the tray region that was searched."""

import numpy as np

from rapnet.perception.geometry import Floor
from rapnet.perception.report import draw_targets


def _floor(found: bool) -> Floor:
    region = np.zeros((60, 80), bool)
    region[10:50, 20:70] = True
    return Floor((np.array([0.0, 0.0, -1.0]), 0.4), region, np.zeros((60, 80), np.float32), found)


def test_the_tray_region_searched_is_outlined_in_yellow():
    img = np.full((60, 80, 3), 40, np.uint8)
    out = draw_targets(img, [], _floor(True))
    yellow = (out[..., 0] < 60) & (out[..., 1] > 150) & (out[..., 2] > 200)
    assert yellow[10, 20:70].mean() > 0.9 and yellow[10:50, 20].mean() > 0.9   # its top and left edges
    assert not yellow[20:40, 30:60].any() and not yellow[:5].any()               # not inside, not beyond
    # no tray found (the region is the whole image): nothing outlined; no floor: as before
    assert np.array_equal(draw_targets(img, [], _floor(False)), draw_targets(img, []))


def test_a_view_of_the_picture_is_cut_out_and_enlarged_before_the_labels_go_on():
    import pytest

    from rapnet.errors import ValueRangeError
    from rapnet.perception.types import Detection, Status, Target
    from rapnet.roi import Box

    img = np.full((60, 80, 3), 40, np.uint8)
    m = np.zeros((60, 80), bool)
    m[30:40, 40:50] = True
    t = Target(1, Detection(Box(40, 30, 10, 10), "bright_red", "2x2", mask=m), Status.OCCLUDED, "hidden")
    out = draw_targets(img, [t], view=Box(30, 20, 40, 30), scale=2.0)
    assert out.shape == (60, 80, 3)
    red = (out[..., 2] > 70) & (out[..., 1] < 60)     # the tint of a target that is not located
    assert red[22:38, 22:38].all()                    # the mask, 10 px from the view's corner, twice as large
    assert not red[22:38, 42:].any() and not red[42:].any()   # beside and below it (the label is above)
    assert red[:20].any()                                       # the label, over the box
    whole = draw_targets(img, [t])
    assert np.array_equal(whole[30:40, 40:50], draw_targets(img, [t], view=Box(0, 0, 80, 60))[30:40, 40:50])
    with pytest.raises(ValueRangeError, match="leaves nothing"):
        draw_targets(img, [t], view=Box(90, 0, 10, 10))


def test_a_record_gives_units_and_what_the_learned_models_said():
    import json

    from rapnet.perception.report import target_record
    from rapnet.perception.types import Detection, Status, Target
    from rapnet.roi import Box

    t = Target(3, Detection(Box(40, 30, 10, 10), "white", "1x4", score=0.91), Status.OK,
               centre_cam_m=np.array([0.01, -0.02, 0.4]), footprint_m=(0.0318, 0.0078), visible_fraction=0.95,
               extra={"size_rule": "2x4", "size_model_p": np.float32(0.8123), "colour_classifier": "light_bluish_grey",
                      "colour_model_p": 0.91, "height_above_floor_m": 0.0113, "top_mask": np.ones((2, 2), bool)})
    r = json.loads(json.dumps(target_record(t)))
    assert r["colour"] == "white" and r["size"] == "1x4" and r["footprint_mm"] == [31.8, 7.8]
    assert r["height_above_floor_mm"] == 11.3 and r["centre_cam_m"] == [0.01, -0.02, 0.4]
    assert r["learned"] == {"size_rule": "2x4", "size_model_p": 0.812, "colour_classifier": "light_bluish_grey",
                            "colour_model_p": 0.91}
    plain = Target(4, Detection(Box(0, 0, 5, 5), "black", "2x2"), Status.OCCLUDED, "hidden")
    assert target_record(plain)["learned"] == {} and target_record(plain)["height_above_floor_mm"] is None
