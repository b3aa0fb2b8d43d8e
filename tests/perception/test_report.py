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
