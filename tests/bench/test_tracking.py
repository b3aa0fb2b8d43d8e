"""The tracker cost bench on a tiny shifted texture."""

from __future__ import annotations

import numpy as np

from rapnet.bench.tracking import shifted, tracker_cost


def test_shifted():
    a = np.arange(12, dtype=np.uint8).reshape(3, 4)
    assert shifted(a, 1, 0).tolist() == [[0, 0, 1, 2], [4, 4, 5, 6], [8, 8, 9, 10]]
    assert shifted(a, 0, 1)[1:].tolist() == a[:2].tolist()


def test_tracker_cost_follows_the_shift():
    rng = np.random.default_rng(0)
    img = np.repeat(rng.integers(0, 255, (120, 160, 1), np.uint8), 3, axis=2)
    r = tracker_cost(img, [(40, 40, 24, 20), (90, 60, 20, 20)], "kcf", frames=5)
    assert r["boxes"] == 2 and r["success"] == 1.0 and r["ms_per_box_median"] > 0
    assert r["max_err_px"] <= 3.0


class _RedSquares:
    def detect(self, image, disparity=None):
        import cv2

        from rapnet.perception.types import Detection
        from rapnet.roi import Box

        m = ((image[..., 2] > 200) & (image[..., 0] < 50)).astype(np.uint8)
        _, _, st, _ = cv2.connectedComponentsWithStats(m)
        return [Detection(Box(*map(int, s[:4])), "red") for s in st[1:]]


def test_tracking_cost_with_a_detector():
    from rapnet.bench.tracking import tracking_cost

    rng = np.random.default_rng(0)
    img = np.repeat(rng.integers(0, 150, (120, 160, 1), np.uint8), 3, axis=2)
    img[30:46, 30:50] = (0, 0, 255)
    img[70:90, 100:116] = (0, 0, 255)
    r = tracking_cost(img, _RedSquares(), "kcf", frames=6, redetect_every=3)
    assert r["targets_first"] == 2 and r["ids_kept_ok"] == 2 and r["new_ids"] == 0 and r["redetects"] == 2
