"""Targets as JSON records and as an annotated picture (masks, boxes, classes, 3D coordinates)."""

from __future__ import annotations

import math
from typing import Optional

import cv2
import numpy as np

from rapnet.perception.types import Status, Target

__all__ = ["target_record", "draw_targets"]


def _mm(v) -> Optional[list]:
    return None if v is None else [round(1000.0 * float(x), 2) for x in v]


def target_record(t: Target) -> dict:
    """A JSON-ready dict of ``t``: positions in metres (``*_m``), sizes and sigmas in mm, yaw in degrees."""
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
    }


def _colour(t: Target) -> tuple[int, int, int]:
    if t.status == Status.OK:
        return (60, 220, 60)
    if t.status in (Status.UNKNOWN_COLOUR, Status.UNKNOWN_SIZE):
        return (0, 200, 255)
    return (60, 60, 255)


def draw_targets(image: np.ndarray, targets: list[Target], floor=None) -> np.ndarray:
    """A copy of the BGR ``image`` with each target's mask tinted, its box, class and position drawn.

    Green: located; orange: unknown colour or size; red: cut, occluded, no disparity or
    no calibration. OK targets show ``x, y, z`` in mm (camera frame) and the top-face outline.
    With ``floor`` (a :class:`~rapnet.perception.geometry.Floor` whose tray was found), the
    outline of the tray region searched is drawn in yellow: where bricks go unfound, it shows
    whether the tray was.
    """
    out = image.copy()
    if floor is not None and floor.tray_found:
        edge, _ = cv2.findContours(floor.region.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, edge, -1, (0, 220, 255), 1, cv2.LINE_AA)
    tint = out.copy()
    for t in targets:
        if t.detection.mask is not None:
            tint[t.detection.mask] = _colour(t)
    out = cv2.addWeighted(tint, 0.35, out, 0.65, 0)
    for t in targets:
        b, c = t.detection.box, _colour(t)
        cv2.rectangle(out, (b.x, b.y), (b.x + b.w - 1, b.y + b.h - 1), c, 1)
        corners = t.extra.get("corners_px")
        if t.ok and corners is not None:
            cv2.polylines(out, [np.round(np.asarray(corners)).astype(np.int32)], True, (255, 255, 255), 1)
        lines = [f"{t.id} {t.label}" if t.ok else f"{t.id} {t.detection.colour} {t.status.value}"]
        if t.ok:
            x, y, z = (1000 * t.centre_cam_m).round().astype(int)
            lines.append(f"{x},{y},{z}mm {math.degrees(t.yaw_cam_rad):.0f}d")
        for k, text in enumerate(lines):
            org = (b.x, max(9, b.y - 3 - 10 * (len(lines) - 1 - k)))
            cv2.putText(out, text, org, cv2.FONT_HERSHEY_PLAIN, 0.75, (0, 0, 0), 2, cv2.LINE_AA)
            cv2.putText(out, text, org, cv2.FONT_HERSHEY_PLAIN, 0.75, c, 1, cv2.LINE_AA)
    return out
