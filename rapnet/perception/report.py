"""Targets as JSON records and as an annotated picture (masks, boxes, classes, 3D coordinates)."""

from __future__ import annotations

import math
from typing import Optional

import cv2
import numpy as np

from rapnet.errors import ValueRangeError
from rapnet.perception.types import Status, Target

__all__ = ["target_record", "draw_targets"]


def _mm(v) -> Optional[list]:
    return None if v is None else [round(1000.0 * float(x), 2) for x in v]


def target_record(t: Target) -> dict:
    """A JSON-ready dict of ``t``: positions in metres (``*_m``), sizes and sigmas in mm, yaw in
    degrees; ``learned``: what the size and colour models said (:data:`_OPINIONS`, where they did)."""
    d = t.detection
    return {
        "id": t.id, "class": d.label, "colour": d.colour, "size": d.size, "status": t.status.value,
        "reason": t.reason, "box": [d.box.x, d.box.y, d.box.w, d.box.h], "score": round(float(d.score), 3),
        "centre_cam_m": None if t.centre_cam_m is None else [round(float(x), 5) for x in t.centre_cam_m],
        "centre_base_m": None if t.centre_base_m is None else [round(float(x), 5) for x in t.centre_base_m],
        "yaw_deg": None if t.yaw_cam_rad is None else round(math.degrees(t.yaw_cam_rad), 2),
        "yaw_base_deg": None if t.yaw_base_rad is None else round(math.degrees(t.yaw_base_rad), 2),
        "footprint_mm": _mm(t.footprint_m), "sigma_mm": _mm(t.sigma_m),
        "top_height": None if t.top_height_m is None else round(float(t.top_height_m), 5),
        "height_above_floor_mm": None if t.extra.get("height_above_floor_m") is None or not t.ok
        else round(1000 * t.extra["height_above_floor_m"], 2),
        "visible_fraction": round(float(t.visible_fraction), 3),
        "learned": _learned(t),
    }


#: What the learned second opinions leave in a target's ``extra``: the size rule's and the
#: classifier's own answers where a model overruled them, and each model's probability of the answer.
_OPINIONS = ("size_rule", "size_model_p", "size_model_none_p", "colour_classifier", "colour_model_p")


def _learned(t: Target) -> dict:
    """The size and colour models' opinions on ``t`` (only the keys they left; floats to 3 places)."""
    return {k: (round(float(t.extra[k]), 3) if k.endswith("_p") else str(t.extra[k]))
            for k in _OPINIONS if k in t.extra}


def _colour(t: Target) -> tuple[int, int, int]:
    if t.status == Status.OK:
        return (60, 220, 60)
    if t.status in (Status.UNKNOWN_COLOUR, Status.UNKNOWN_SIZE):
        return (0, 200, 255)
    if t.status == Status.NOT_A_BRICK:
        return (160, 160, 160)
    return (60, 60, 255)


def draw_targets(image: np.ndarray, targets: list[Target], floor=None, view=None, scale: float = 1.0) -> np.ndarray:
    """A copy of the BGR ``image`` with each target's mask tinted, its box, class and position drawn.

    Green: located; orange: unknown colour or size; grey: no brick (the size model's ``none``);
    red: cut, occluded, no disparity or no calibration. OK targets show ``x, y, z`` in mm (camera frame) and the top-face outline.
    With ``floor`` (a :class:`~rapnet.perception.geometry.Floor` whose tray was found), the
    outline of the tray region searched is drawn in yellow: where bricks go unfound, it shows
    whether the tray was. With ``view`` (a :class:`~rapnet.roi.Box`), only that part of the
    image is drawn, enlarged ``scale`` times before the labels go on (a tray that fills a
    quarter of the frame, with labels that stay legible).
    """
    x0, y0 = (0, 0) if view is None else (view.x, view.y)
    H, W = image.shape[:2]
    x1, y1 = (W, H) if view is None else (min(W, view.x + view.w), min(H, view.y + view.h))
    if not (0 <= x0 < x1 and 0 <= y0 < y1) or not scale > 0:
        raise ValueRangeError(f"draw_targets: view {view} leaves nothing of a {W}x{H} image at scale {scale}")
    size = (max(1, round((x1 - x0) * scale)), max(1, round((y1 - y0) * scale)))

    def fit(img, interp):   # the view of a full-size array, at the drawing's size
        part = np.ascontiguousarray(img[y0:y1, x0:x1])
        return part if scale == 1.0 else cv2.resize(part, size, interpolation=interp)

    def mask(m):
        return fit(m.astype(np.uint8), cv2.INTER_NEAREST).astype(bool)

    def pt(x, y):
        return int(round((x - x0) * scale)), int(round((y - y0) * scale))

    out = fit(image, cv2.INTER_LINEAR).copy()
    if floor is not None and floor.tray_found:
        edge, _ = cv2.findContours(mask(floor.region).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, edge, -1, (0, 220, 255), 1, cv2.LINE_AA)
    tint = out.copy()
    for t in targets:
        if t.detection.mask is not None:
            tint[mask(t.detection.mask)] = _colour(t)
    out = cv2.addWeighted(tint, 0.35, out, 0.65, 0)
    for t in targets:
        b, c = t.detection.box, _colour(t)
        (bx, by), (bx1, by1) = pt(b.x, b.y), pt(b.x + b.w, b.y + b.h)
        cv2.rectangle(out, (bx, by), (bx1 - 1, by1 - 1), c, 1)
        corners = t.extra.get("corners_px")
        if t.ok and corners is not None:
            q = (np.asarray(corners, np.float64) - [x0, y0]) * scale
            cv2.polylines(out, [np.round(q).astype(np.int32)], True, (255, 255, 255), 1)
        lines = [f"{t.id} {t.label}" if t.ok else f"{t.id} {t.detection.colour} {t.status.value}"]
        if t.ok:
            x, y, z = (1000 * t.centre_cam_m).round().astype(int)
            lines.append(f"{x},{y},{z}mm {math.degrees(t.yaw_cam_rad):.0f}d")
        for k, text in enumerate(lines):
            org = (bx, max(9, by - 3 - 10 * (len(lines) - 1 - k)))
            # a dark edge one pixel around the text (a thicker stroke would advance each glyph further)
            for dx, dy in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                cv2.putText(out, text, (org[0] + dx, org[1] + dy), cv2.FONT_HERSHEY_PLAIN, 0.75, (0, 0, 0), 1, cv2.LINE_AA)
            cv2.putText(out, text, org, cv2.FONT_HERSHEY_PLAIN, 0.75, c, 1, cv2.LINE_AA)
    return out
