"""The types perception hands on: detections in the image, and located targets in 3D.

A :class:`Detection` is what a detector (colour/shape, or an ONNX network) finds in the
left rectified image; a :class:`Target` is a detection after localisation: its pose in
the camera frame (OpenCV: x right, y down, z forward) and, where ``T_base_cam`` is known,
in the robot base frame (x forward, y left, z up). Metres and radians throughout.

Every target carries a :class:`Status` and a human-readable ``reason``: a target that
could not be located has ``status != Status.OK`` and no position (``None``), never a
made-up one.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Optional, Protocol, Sequence

import numpy as np

from rapnet.roi import Box

__all__ = ["Status", "Detection", "Target", "Detector", "class_name", "parse_class_name"]


class Status(str, enum.Enum):
    """Why a target has (or has no) position."""

    OK = "ok"
    CUT_BY_BORDER = "cut_by_border"        # the brick leaves the image: footprint unknown
    NO_DISPARITY = "no_disparity"          # too few valid disparities inside the mask
    UNKNOWN_COLOUR = "unknown_colour"      # a blob of a colour the config does not name
    UNKNOWN_SIZE = "unknown_size"          # footprint fits no known brick size
    NO_CALIBRATION = "no_calibration"      # the rig has no rectified calibration (no f, B)
    OCCLUDED = "occluded"                  # too little of the top face is visible
    LOST = "lost"                          # a tracked target the tracker lost
    NOT_A_BRICK = "not_a_brick"            # the size model takes it for no brick (a distractor, the tray, a mix)


def class_name(colour: str, size: Optional[str]) -> str:
    """The class label of a brick: ``'bright_red/2x4'`` (``'bright_red/?'`` for no size)."""
    return f"{colour}/{size if size else '?'}"


def parse_class_name(label: str) -> tuple[str, Optional[str]]:
    """Inverse of :func:`class_name`: ``'bright_red/2x4'`` -> ``('bright_red', '2x4')``."""
    colour, _, size = label.partition("/")
    return colour, (None if size in ("", "?") else size)


@dataclass
class Detection:
    """One object found in the left rectified image.

    Attributes:
        box: bounding box in image pixels.
        colour: colour name from the detection config (e.g. ``'bright_red'``), or ``'unknown'``.
        size: brick size (``'2x4'``, studs long x short) if the detector decided one, else None.
        score: detector confidence in [0, 1].
        mask: bool (H, W) mask over the *whole* image, or None (box only).
        status: ``Status.OK`` or why the detection is doubtful (e.g. cut by the border).
        reason: human-readable reason that goes with a non-OK status.
    """

    box: Box
    colour: str
    size: Optional[str] = None
    score: float = 1.0
    mask: Optional[np.ndarray] = None
    status: Status = Status.OK
    reason: str = ""

    @property
    def label(self) -> str:
        return class_name(self.colour, self.size)


@dataclass
class Target:
    """A detection located in 3D (all positions None unless ``status`` is OK).

    Attributes:
        id: a number unique within one frame (and kept by the tracker across frames).
        detection: the detection it came from.
        centre_cam_m: (3,) centre of the brick's top face in the camera frame, metres.
        yaw_cam_rad: yaw of the long side about the camera's optical axis, mod the brick's symmetry.
        footprint_m: (long, short) side of the top face, metres.
        sigma_m: (3,) one-sigma uncertainty of ``centre_cam_m`` (x, y, z), metres.
        centre_base_m: (3,) the same point in the robot base frame, or None without ``T_base_cam``.
        yaw_base_rad: yaw about the base z axis, or None.
        top_height_m: height of the top face above the base frame's z = 0, or None.
        visible_fraction: fraction of the expected top face that the mask covers.
        status / reason: as in :class:`Detection`.
        doubt: why a located (OK) target's measurement is less sure than usual, e.g. its ROI
            match and the detection disparity disagree on its height; '' when there is no
            such reason. A pick loop takes doubtful targets only when no sure one is left.
    """

    id: int
    detection: Detection
    status: Status = Status.OK
    reason: str = ""
    centre_cam_m: Optional[np.ndarray] = None
    yaw_cam_rad: Optional[float] = None
    footprint_m: Optional[tuple[float, float]] = None
    sigma_m: Optional[np.ndarray] = None
    centre_base_m: Optional[np.ndarray] = None
    yaw_base_rad: Optional[float] = None
    top_height_m: Optional[float] = None
    visible_fraction: float = 1.0
    extra: dict = field(default_factory=dict)
    doubt: str = ""

    @property
    def label(self) -> str:
        return self.detection.label

    @property
    def ok(self) -> bool:
        return self.status == Status.OK


class Detector(Protocol):
    """Anything that finds bricks in a left rectified image (BGR uint8, H x W x 3).

    ``disparity`` (float32 H x W, NaN invalid) is optional help, e.g. for splitting touching
    bricks of one colour at disparity steps; detectors that do not use it ignore it.
    """

    def detect(self, image: np.ndarray, disparity: Optional[np.ndarray] = None) -> Sequence[Detection]:
        ...
