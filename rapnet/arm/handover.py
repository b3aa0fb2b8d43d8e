"""Handover: follow an object held in front of the cameras, bring the tool to it, and close
the gripper once it has stayed within the grasp tolerance for a set number of frames
(the handover talk: detect once, track, match only in the box, grasp when steady).

:class:`HandoverController` is the decision logic alone: fed, frame by frame, the object's
grasp point in the base frame (or None when perception lost it) and the tool's position,
it says what the arm should do. The loop that renders or grabs frames, perceives and
drives the arm is :func:`rapnet.pipeline.run_handover`.
"""

from __future__ import annotations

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
        tolerance: the tool counts as at the object within this distance.
        hold_frames: consecutive frames within tolerance before the gripper closes.
        lost_frames: frames without the object before the handover gives up.
        max_step: the largest tool displacement commanded per frame (smooth following).
    """

    tolerance: float = 0.006
    hold_frames: int = 5
    lost_frames: int = 15
    max_step: float = 0.03

    def __post_init__(self) -> None:
        if not (self.tolerance > 0 and self.max_step > 0 and math.isfinite(self.tolerance + self.max_step)):
            raise ConfigError(f"handover tolerance and max_step must be > 0 m, got {self.tolerance}, {self.max_step}")
        if self.hold_frames < 1 or self.lost_frames < 1:
            raise ConfigError(f"hold_frames and lost_frames must be >= 1, got {self.hold_frames}, {self.lost_frames}")


class Action(str, enum.Enum):
    MOVE = "move"            # move the tool to Decision.position
    WAIT = "wait"            # hold still (object lost for a moment, or out of reach)
    CLOSE = "close"          # close the gripper: the object has been steady at the tool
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
        self.steady = 0
        self.lost = 0
        self.closed = False

    def step(self, grasp_point: Optional[np.ndarray], tool_point: np.ndarray) -> Decision:
        """The decision for one frame.

        Args:
            grasp_point: (3,) where the tool should be to take the object (base frame), or
                None when perception has no fix on the object this frame.
            tool_point: (3,) where the tool is now (base frame).
        """
        cfg = self.config
        if self.closed:
            return Decision(Action.WAIT, reason="gripper already closed")
        if grasp_point is None or not np.all(np.isfinite(grasp_point)):
            self.steady = 0
            self.lost += 1
            if self.lost >= cfg.lost_frames:
                return Decision(Action.GIVE_UP, reason=f"object not seen for {self.lost} frames")
            return Decision(Action.WAIT, reason="object not seen this frame")
        self.lost = 0
        g = np.asarray(grasp_point, np.float64)
        tool = np.asarray(tool_point, np.float64)
        err = float(np.linalg.norm(g - tool))
        if err <= cfg.tolerance:
            self.steady += 1
            if self.steady >= cfg.hold_frames:
                self.closed = True
                return Decision(Action.CLOSE, g, reason=f"within {err * 1000:.1f} mm for {self.steady} frames")
            return Decision(Action.MOVE, g, reason=f"within tolerance ({self.steady}/{cfg.hold_frames} frames)")
        self.steady = 0
        step = g - tool
        if err > cfg.max_step:
            step *= cfg.max_step / err
        goal = tool + step
        try:
            ik(self.arm, goal, 0.0, tool=self.tool, yaw_period=math.pi)
        except UnreachableError as exc:
            return Decision(Action.WAIT, reason=f"object out of reach: {exc}")
        return Decision(Action.MOVE, goal, reason=f"{err * 1000:.1f} mm from the object")
