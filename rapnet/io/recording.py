"""Rerun recordings of a pick episode: images, disparity, 3D points, targets and the arm.

Rerun (``rerun-sdk``, the optional extra ``viz``) is the viewer robotics people open:
``rerun run.rrd``. The recorder writes a ``.rrd`` file; a run without ``--record`` makes
no recorder, and asking for one without the package installed says how to install it.

Entity paths: ``world/cam`` (pose and pinhole), ``world/cam/left`` (image),
``world/cam/depth`` (depth image from the disparity, metres), ``world/targets`` (brick
centres in the base frame, with labels), ``world/arm/tool`` (tool point),
``arm/joints/<name>`` (joint angles, degrees, over time), ``log`` (text). The file is
streamed as it is written (Rerun's own format), not written atomically: an interrupted
run leaves the frames recorded so far.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from rapnet.errors import ConfigError

__all__ = ["Recorder", "open_recorder"]


class Recorder:
    """A Rerun recording stream saving to ``path``; every ``log_*`` call is stamped with the
    current step (``set_step``) and simulated or wall time (``set_time_s``)."""

    def __init__(self, path: str | os.PathLike, app: str = "rapnet") -> None:
        try:
            import rerun as rr
        except ImportError:
            raise ConfigError("--record needs the Rerun SDK: pip install -c constraints.txt 'rapnet[viz]' "
                              "(or pip install rerun-sdk)") from None
        self.rr = rr
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.stream = rr.RecordingStream(app)
        self.stream.save(str(self.path))
        self.stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def set_step(self, step: int, time_s: Optional[float] = None) -> None:
        self.stream.set_time("step", sequence=int(step))
        if time_s is not None:
            self.stream.set_time("sim_time", duration=float(time_s))

    def log_camera(self, left: np.ndarray, T_base_cam: Optional[np.ndarray], focal_px: float,
                   principal: tuple[float, float], disparity: Optional[np.ndarray] = None,
                   baseline_m: Optional[float] = None) -> None:
        rr = self.rr
        h, w = left.shape[:2]
        if T_base_cam is not None:
            self.stream.log("world/cam", rr.Transform3D(translation=T_base_cam[:3, 3], mat3x3=T_base_cam[:3, :3]))
        self.stream.log("world/cam", rr.Pinhole(focal_length=float(focal_px), principal_point=list(principal),
                                                 width=w, height=h, camera_xyz=rr.ViewCoordinates.RDF))
        rgb = left[..., ::-1] if left.ndim == 3 else left
        self.stream.log("world/cam/left", rr.Image(np.ascontiguousarray(rgb)))
        if disparity is not None and baseline_m:
            with np.errstate(divide="ignore", invalid="ignore"):
                z = np.where(disparity > 0, focal_px * baseline_m / disparity, 0.0).astype(np.float32)
            self.stream.log("world/cam/depth", rr.DepthImage(np.nan_to_num(z, nan=0.0), meter=1.0))

    def log_targets(self, centres: np.ndarray, labels: Sequence[str], colours: Optional[np.ndarray] = None) -> None:
        rr = self.rr
        c = np.asarray(centres, np.float64).reshape(-1, 3)
        self.stream.log("world/targets", rr.Points3D(c, labels=list(labels), radii=0.004,
                                                     colors=None if colours is None else np.asarray(colours)))

    def log_arm(self, joints: np.ndarray, tool_point: np.ndarray, names: Sequence[str], holding: bool = False) -> None:
        rr = self.rr
        for n, v in zip(names, np.degrees(np.asarray(joints, np.float64))):
            self.stream.log(f"arm/joints/{n}", rr.Scalars(float(v)))
        self.stream.log("world/arm/tool", rr.Points3D(np.asarray(tool_point).reshape(1, 3), radii=0.006,
                                                      colors=[(255, 64, 64)] if holding else [(200, 200, 200)]))

    def log_text(self, text: str) -> None:
        self.stream.log("log", self.rr.TextLog(text))

    def close(self) -> None:
        self.stream.flush()
        # the .rrd file is complete once the stream is flushed and dropped
        del self.stream


def open_recorder(path: Optional[str | os.PathLike]) -> Optional[Recorder]:
    """A :class:`Recorder` for ``path``, or None when no recording was asked for."""
    return None if path is None else Recorder(path)
