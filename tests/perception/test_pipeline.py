import numpy as np

from rapnet.perception.config import PerceptionConfig
from rapnet.perception.localise import Measurement
from rapnet.perception.pipeline import _heights_agree
from rapnet.perception.types import Status


def _case(top_m: float, n: int = 100):
    mask = np.zeros((20, 20), bool)
    mask[5:15, 5:15] = True
    height = np.full((20, 20), np.nan, np.float32)
    height[mask] = np.linspace(0.006, 0.012, int(mask.sum()))   # the detection disparity's heights: top ~11 mm
    return Measurement(Status.OK, height_above_floor_m=top_m), mask, height


def test_a_roi_top_far_above_the_detection_disparity_disagrees():
    cfg = PerceptionConfig()    # top band 3 mm + step 8 mm
    m, mask, height = _case(0.085)
    assert not _heights_agree(m, mask, height, cfg)
    m, mask, height = _case(0.0105)
    assert _heights_agree(m, mask, height, cfg)
    m, mask, height = _case(-0.002)   # below the detection's top by 13 mm
    assert not _heights_agree(m, mask, height, cfg)


def test_too_few_detection_heights_never_overrule():
    m, mask, height = _case(0.085)
    height[:] = np.nan
    height[5, 5:10] = 0.01
    assert _heights_agree(m, mask, height, PerceptionConfig())
    assert _heights_agree(Measurement(Status.NO_DISPARITY), mask, height, PerceptionConfig())
