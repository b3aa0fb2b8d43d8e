"""Handover: follow an object held out in front of the cameras, and take it with the
gripper once it is held steady within the grasp tolerance for a set number of frames
(the handover talk: detect once, track, match only in the box, grasp when steady).

:class:`HandoverController` is the decision logic alone. Fed frame by frame the object's
grasp point in the base frame (or None when perception has lost it), it keeps the last
``hold_frames`` fixes; once they all lie within ``tolerance`` of their mean, and that
point is reachable, it says GRASP there: the arm moves the tool to it and closes the
gripper. The arm waits out of the cameras' view until then: reaching in would hide the
object from a camera above it (the Dobot's forearm passes over the tool), so the object
is watched, not the tool (whose position FK gives exactly).

The loop that captures frames, perceives and drives the arm is
:func:`rapnet.pipeline.run_handover`.
"""

from __future__ import annotations

import collections
import enum
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from rapnet.arm.kinematics import ArmModel, ik
from rapnet.errors import ConfigError, UnreachableError

__all__ = ["HandoverConfig", "Action", "Decision", "HandoverController"]


@dataclass(frozen=True)
class HandoverConfig:
    """Args (metres, frames):
        tolerance: the object counts as held steady while its fixes stay this close to
            their mean.
        hold_frames: consecutive steady frames before the grasp.
        lost_frames: frames without the object before the handover gives up.
    """

    tolerance: float = 0.006
    hold_frames: int = 5
    lost_frames: int = 15

    def __post_init__(self) -> None:
        if not (self.tolerance > 0 and math.isfinite(self.tolerance)):
            raise ConfigError(f"handover tolerance must be > 0 m, got {self.tolerance}")
        if self.hold_frames < 1 or self.lost_frames < 1:
            raise ConfigError(f"hold_frames and lost_frames must be >= 1, got {self.hold_frames}, {self.lost_frames}")


class Action(str, enum.Enum):
    WAIT = "wait"            # keep watching (object moving, lost for a moment, or out of reach)
    GRASP = "grasp"          # move the tool to Decision.position and close the gripper
    GIVE_UP = "give_up"      # the object has been lost for too long


@dataclass(frozen=True)
class Decision:
    action: Action
    position: Optional[np.ndarray] = None
    reason: str = ""


class HandoverController:
    """Frame-by-frame handover decisions (see the module docstring)."""

    def __init__(self, arm: ArmModel, config: HandoverConfig = HandoverConfig(), tool: Optional[str] = None) -> None:
        self.arm, self.config, self.tool = arm, config, tool
        self.fixes: collections.deque = collections.deque(maxlen=config.hold_frames)
        self.lost = 0
        self.done = False

    def step(self, grasp_point: Optional[np.ndarray]) -> Decision:
        """The decision for one frame; ``grasp_point`` (3,) is where the tool should be to
        take the object (base frame), or None when perception has no fix this frame."""
        cfg = self.config
        if self.done:
            return Decision(Action.WAIT, reason="already grasped")
        if grasp_point is None or not np.all(np.isfinite(grasp_point)):
            self.fixes.clear()
            self.lost += 1
            if self.lost >= cfg.lost_frames:
                return Decision(Action.GIVE_UP, reason=f"object not seen for {self.lost} frames")
            return Decision(Action.WAIT, reason="object not seen this frame")
        self.lost = 0
        self.fixes.append(np.asarray(grasp_point, np.float64))
        pts = np.array(self.fixes)
        mean = pts.mean(axis=0)
        spread = float(np.linalg.norm(pts - mean, axis=1).max())
        if len(pts) < cfg.hold_frames or spread > cfg.tolerance:
            return Decision(Action.WAIT, reason=f"object moving: {spread * 1000:.1f} mm over {len(pts)} frames")
        try:
            ik(self.arm, mean, 0.0, tool=self.tool, yaw_period=math.pi)
        except UnreachableError as exc:
            return Decision(Action.WAIT, reason=f"object out of reach: {exc}")
        self.done = True
        return Decision(Action.GRASP, mean, reason=f"steady within {spread * 1000:.1f} mm for {len(pts)} frames")
