"""MultiTracker on synthetic sequences of coloured rectangles, with a real (trivial) detector."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from rapnet.errors import ConfigError, ShapeError
from rapnet.perception.track import MultiTracker, TrackConfig, associate, create_tracker
from rapnet.perception.types import Detection, Status
from rapnet.roi import Box

COLOURS = {"red": (0, 0, 255), "green": (0, 200, 0), "blue": (255, 0, 0)}


class ThresholdDetector:
    """Finds the rectangles of COLOURS: pixels within 40 of a colour, connected components."""

    def __init__(self) -> None:
        self.calls = 0

    def detect(self, image, disparity=None):
        self.calls += 1
        out = []
        for name, bgr in COLOURS.items():
            m = (np.abs(image.astype(np.int16) - np.array(bgr, np.int16)).max(axis=2) < 40).astype(np.uint8)
            n, _, stats, _ = cv2.connectedComponentsWithStats(m)
            for x, y, w, h, area in stats[1:]:
                if area >= 20:
                    out.append(Detection(Box(int(x), int(y), int(w), int(h)), name))
        return out


_BG = cv2.GaussianBlur((np.random.default_rng(0).integers(60, 140, (120, 160, 1)) * np.ones((1, 1, 3))).astype(np.uint8),
                       (0, 0), 1.5)


def scene(rects):
    """A 160x120 frame with rectangles {name: (x, y, w, h)} on a textured grey background."""
    im = _BG.copy()
    for name, (x, y, w, h) in rects.items():
        im[y:y + h, x:x + w] = COLOURS[name]
    return im


def truth(k):
    return {"red": (20 + 2 * k, 20 + k, 16, 12), "green": (100 - 2 * k, 30, 14, 14), "blue": (60, 90 - k, 20, 10)}


@pytest.mark.parametrize("kind", ["kcf", "csrt"])
@pytest.mark.parametrize("every", [0, 5])
def test_ids_kept_and_boxes_follow(kind, every):
    det = ThresholdDetector()
    mt = MultiTracker(det, TrackConfig(tracker=kind, redetect_every=every))
    first = {t.detection.colour: t.id for t in mt.update(scene(truth(0))).targets}
    assert sorted(first) == ["blue", "green", "red"]
    for k in range(1, 16):
        f = mt.update(scene(truth(k)))
        assert {t.detection.colour: t.id for t in f.targets} == first
        for t in f.targets:
            x, y, w, h = truth(k)[t.detection.colour]
            b = t.detection.box
            assert t.status == Status.OK
            assert abs(b.x - x) <= 3 and abs(b.y - y) <= 3 and abs(b.w - w) <= 3 and abs(b.h - h) <= 3, (k, t)
        assert f.timings.track_s > 0 and f.timings.tracked == 3
    assert det.calls == (1 if every == 0 else 1 + 15 // every)
    assert [h.redetect_reason for h in mt.history if h.redetect_reason] == ["scheduled"] * (det.calls - 1)


def test_vanishing_target_is_lost_then_found_again_with_its_id():
    det = ThresholdDetector()
    mt = MultiTracker(det, TrackConfig(tracker="kcf", redetect_every=3))
    ids = {t.detection.colour: t.id for t in mt.update(scene(truth(0))).targets}
    statuses = []
    for k in range(1, 13):
        r = truth(k)
        if 4 <= k < 9:
            del r["red"]                     # the red brick is lifted away ...
        elif k >= 9:
            r["red"] = truth(3)["red"]       # ... and put back where it was
        f = mt.update(scene(r))
        by = {t.id: t for t in f.targets}
        statuses.append(by[ids["red"]].status)
        assert by[ids["green"]].status == Status.OK and by[ids["blue"]].status == Status.OK
    # a tracker may go on "following" the background where the brick was (KCF does here);
    # the scheduled re-detection (frames 3, 6, 9, ...) finds it gone by frame 6 at the latest ...
    assert all(s == Status.LOST for s in statuses[5:8]), statuses
    assert mt.history[6].redetect_reason in ("scheduled", "lost", "drift")
    # ... and it is back with the same id at the first re-detection after it reappears (frame 9)
    assert statuses[8] == Status.OK
    assert max(t.id for t in f.targets) == 3            # no new ids were handed out


def test_lost_target_is_dropped_after_max_lost_frames():
    mt = MultiTracker(ThresholdDetector(), TrackConfig(tracker="kcf", redetect_every=2, max_lost_frames=3))
    mt.update(scene(truth(0)))
    for k in range(1, 8):
        r = truth(k)
        del r["blue"]
        f = mt.update(scene(r))
    assert sorted(t.detection.colour for t in f.targets) == ["green", "red"]


def test_request_redetect_and_timings():
    det = ThresholdDetector()
    mt = MultiTracker(det, TrackConfig(tracker="kcf", redetect_every=0))
    f0 = mt.update(scene(truth(0)))
    assert f0.timings.detect_s > 0 and f0.timings.track_s == 0
    mt.update(scene(truth(1)))
    mt.request_redetect()
    f2 = mt.update(scene(truth(2)))
    assert f2.timings.redetect_reason == "requested" and f2.timings.redetect_s > 0 and det.calls == 2
    f3 = mt.update(scene(truth(3)))
    assert f3.timings.redetect_reason == "" and det.calls == 2
    assert f3.timings.total_s == pytest.approx(f3.timings.track_s)


def test_new_brick_gets_a_new_id():
    mt = MultiTracker(ThresholdDetector(), TrackConfig(tracker="kcf", redetect_every=2))
    r = truth(0)
    del r["blue"]
    ids = {t.detection.colour: t.id for t in mt.update(scene(r)).targets}
    for k in range(1, 5):
        f = mt.update(scene(truth(k)))
    got = {t.detection.colour: t.id for t in f.targets}
    assert got["red"] == ids["red"] and got["green"] == ids["green"] and got["blue"] == 3


def test_associate_hungarian():
    a = [Box(0, 0, 10, 10), Box(20, 0, 10, 10)]
    b = [Box(21, 0, 10, 10), Box(1, 0, 10, 10), Box(80, 80, 5, 5)]
    assert sorted(associate(a, b, 0.3)) == [(0, 1), (1, 0)]
    assert associate(a, b, 0.3, np.array([[False, False, True], [True, False, False]])) == [(1, 0)]
    assert associate([], b, 0.3) == []


def test_bad_input():
    with pytest.raises(ConfigError, match="tracker"):
        TrackConfig(tracker="mosse")
    with pytest.raises(ConfigError, match="match_iou"):
        TrackConfig(match_iou=0.0)
    with pytest.raises(ConfigError, match="unknown tracker"):
        create_tracker("boosting")
    mt = MultiTracker(ThresholdDetector())
    with pytest.raises(ShapeError, match="uint8"):
        mt.update(np.zeros((10, 10), np.float32))


class FlakyDetector(ThresholdDetector):
    """Misses the green rectangle on its second call, as a weak detector does now and then."""

    def detect(self, image, disparity=None):
        out = super().detect(image)
        return [d for d in out if d.colour != "green"] if self.calls == 2 else out


def test_a_brick_missed_once_keeps_its_id_and_is_followed_meanwhile():
    mt = MultiTracker(FlakyDetector(), TrackConfig(tracker="kcf", redetect_every=4))
    green = next(t.id for t in mt.update(scene(truth(0))).targets if t.detection.colour == "green")
    seen = {}
    for k in range(1, 9):
        f = mt.update(scene(truth(k)))
        seen[k] = next(t for t in f.targets if t.id == green)
    assert seen[4].status == Status.LOST and "no longer finds" in seen[4].reason
    x, y, _, _ = truth(6)["green"]
    assert abs(seen[6].detection.box.x - x) <= 3 and abs(seen[6].detection.box.y - y) <= 3   # still followed
    assert seen[8].status == Status.OK and len(f.targets) == 3                               # confirmed again


def test_load_track_config(tmp_path):
    from rapnet.perception.track import load_track_config

    cfg = load_track_config()
    assert cfg == TrackConfig(redetect_every=10)       # the shipped defaults file
    assert load_track_config("default", tracker="csrt", redetect_every=None).tracker == "csrt"
    p = tmp_path / "t.yaml"
    p.write_text("tracker: csrt\nmax_lost_frames: 5\n")
    assert load_track_config(p).max_lost_frames == 5
    p.write_text("trcker: csrt\n")
    with pytest.raises(ConfigError, match="trcker"):
        load_track_config(p)
    with pytest.raises(ConfigError, match="not found"):
        load_track_config("nope")
