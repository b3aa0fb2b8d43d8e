"""The simulated cell's MuJoCo world: the bin scene of the dataset renderer, the arm, the
sorting bins of the cell config and, optionally, a brick on a scripted handover path.

Frames: the WORLD frame is the renderer's (tray centre on the table at the origin, z up,
tray floor at z = 0.006); the BASE frame is the arm's (``rapnet.arm.kinematics``). The two
differ by a translation only: the cell config's ``tray_centre_mm`` is where the world
origin lies in the base frame, so ``T_world_base`` = translation(-tray_centre).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from rapnet.arm.cell import Cell
from rapnet.errors import ConfigError
from rapnet.render.config import BinConfig, load_scene_config

__all__ = ["HandoverPath", "World", "default_cell_scene_path", "default_sim_cell_path", "load_cell_scene", "build_world", "T_world_base_of"]

_SCENES = Path(__file__).resolve().parent.parent / "configs" / "scenes"
BIN_WALL_M = 0.03
BIN_THICK_M = 0.003
_BIN_COLOURS = ((0.80, 0.55, 0.15), (0.20, 0.45, 0.75), (0.30, 0.60, 0.30), (0.55, 0.55, 0.58))


def default_sim_cell_path() -> Path:
    """``configs/arm/cell_sim.yaml``: cell.yaml with the simulated mount's T_base_cam."""
    return _SCENES.parent / "arm" / "cell_sim.yaml"


def default_cell_scene_path() -> Path:
    return _SCENES / "bin_cell.yaml"


def load_cell_scene(cell: Cell, path: str | os.PathLike | None = None, bricks: Optional[int] = None) -> BinConfig:
    """The bin scene config of the cell: ``path`` (default ``configs/scenes/bin_cell.yaml``)
    with the tray size taken from ``cell`` and, if given, exactly ``bricks`` bricks."""
    cfg = load_scene_config("bin", path if path is not None else default_cell_scene_path())
    L, W = (float(v) for v in cell.tray_inner)
    cfg = dataclasses.replace(cfg, tray_length_m=(L, L), tray_width_m=(W, W))
    if bricks is not None:
        if not 0 <= int(bricks) <= 200:
            raise ConfigError(f"bricks: expected 0..200, got {bricks}")
        cfg = dataclasses.replace(cfg, bricks=(int(bricks), int(bricks)))
    return cfg


def T_world_base_of(cell: Cell) -> np.ndarray:
    """4x4 pose of the base frame in the world (the tray centre is the world origin)."""
    T = np.eye(4)
    T[:3, 3] = -np.asarray(cell.tray_centre, np.float64)
    return T


@dataclass(frozen=True)
class HandoverPath:
    """A brick held in the air on a scripted path, in the BASE frame (metres, radians, s).

    Its centre is ``centre_m + amplitude_m * sin(2 pi t / period_s + phase_rad)`` (each
    axis with its own phase) and its long axis turns to ``yaw + yaw_amplitude *
    sin(2 pi t / period_s)``, with t the simulation time.
    """

    centre_m: tuple[float, float, float] = (0.22, 0.0, 0.12)
    amplitude_m: tuple[float, float, float] = (0.02, 0.06, 0.015)
    phase_rad: tuple[float, float, float] = (math.pi / 2, 0.0, 0.0)
    period_s: float = 8.0
    yaw: float = 0.0
    yaw_amplitude: float = 0.3
    size: str = "2x4"
    colour: str = "bright_red"

    def __post_init__(self) -> None:
        for n in ("centre_m", "amplitude_m", "phase_rad"):
            v = np.asarray(getattr(self, n), np.float64)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ConfigError(f"handover.{n}: expected 3 finite numbers, got {getattr(self, n)!r}")
        if not (math.isfinite(self.period_s) and self.period_s > 0):
            raise ConfigError(f"handover.period_s: expected > 0 s, got {self.period_s}")

    def pose(self, t: float) -> tuple[np.ndarray, float]:
        """Centre (3,) in the base frame and yaw (radians) at time ``t``."""
        w = 2 * math.pi / self.period_s
        p = np.asarray(self.centre_m) + np.asarray(self.amplitude_m) * np.sin(w * t + np.asarray(self.phase_rad))
        return p, self.yaw + self.yaw_amplitude * math.sin(w * t)

    def velocity(self, t: float) -> tuple[np.ndarray, float]:
        """Linear (3,) m/s and yaw rate rad/s at time ``t``."""
        w = 2 * math.pi / self.period_s
        v = np.asarray(self.amplitude_m) * w * np.cos(w * t + np.asarray(self.phase_rad))
        return v, self.yaw_amplitude * w * math.cos(w * t)


@dataclass
class World:
    """A compiled cell world (see :func:`build_world`)."""

    builder: object
    model: object
    data: object
    g2i: np.ndarray
    choices: dict
    T_world_base: np.ndarray
    T_world_cam: np.ndarray
    handover_id: Optional[int] = None
    bins: dict = field(default_factory=dict)


def _add_bins(b, cell: Cell, T_world_base: np.ndarray) -> dict:
    """Static sorting bins (floor + four walls, colliding) at the cell's bin centres."""
    from rapnet.render.gl import import_mujoco

    mujoco = import_mujoco()

    out = {}
    for k, sb in enumerate(cell.bins):
        c = T_world_base[:3, :3] @ sb.centre + T_world_base[:3, 3]
        mat = b.weak_material(_BIN_COLOURS[k % len(_BIN_COLOURS)], specular=0.2, shininess=0.3)
        body = b.spec.worldbody.add_body(name=f"sortbin_{sb.name}", pos=c.tolist())
        lx, ly = (float(v) / 2 for v in sb.inner)
        t, h = BIN_THICK_M, BIN_WALL_M
        boxes = {"floor": ((lx + t, ly + t, t / 2), (0, 0, t / 2))}
        for s in (-1, 1):
            boxes[f"wx{s:+d}"] = ((t / 2, ly + t, h / 2), (s * (lx + t / 2), 0, h / 2))
            boxes[f"wy{s:+d}"] = ((lx, t / 2, h / 2), (0, s * (ly + t / 2), h / 2))
        for name, (size, pos) in boxes.items():
            body.add_geom(name=f"sortbin_{sb.name}_{name}", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(size),
                          pos=list(pos), material=mat)
        out[sb.name] = {"centre_world": c.round(6).tolist(), "inner_m": [2 * lx, 2 * ly], "wall_m": h}
    return out


def _add_overview(b) -> None:
    """A free camera ``overview`` looking at the whole cell from the front right."""
    from rapnet.render.rig import cv_to_mujoco_quat, look_at

    T = look_at((0.32, -0.62, 0.52), (-0.12, 0.0, 0.04), up=(0, 0, 1))
    b.spec.worldbody.add_camera(name="overview", pos=T[:3, 3].tolist(), quat=cv_to_mujoco_quat(T[:3, :3]).tolist(),
                                fovy=55.0)


def build_world(cell: Cell, cfg: BinConfig, rig, seed: int, tool, handover: Optional[HandoverPath] = None) -> World:
    """Build and compile the cell's world (bodies at their drop poses; nothing settled yet).

    Args:
        cell: the work cell (arm, tray, bins; base frame).
        cfg: the bin scene (see :func:`load_cell_scene`).
        rig: the :class:`~rapnet.render.rig.RenderRig` of the fixed mount.
        seed: seeds every random choice (textures, lights, bricks).
        tool: the :class:`~rapnet.arm.kinematics.Tool` whose point the arm's ``arm_tool`` site is.
        handover: a scripted brick in the air, or None.
    """
    from rapnet.render.bin import add_brick, build_bin
    from rapnet.render.sample import sample_rng
    from rapnet.render.scene import SceneBuilder
    from rapnet.sim.arm_body import add_arm

    b = SceneBuilder(sample_rng(seed, 0), rig, tex_size=128)
    choices = build_bin(b, cfg)
    T_wb = T_world_base_of(cell)
    bins = _add_bins(b, cell, T_wb)
    choices["arm"] = add_arm(b, cell.arm, tool, T_wb)
    hid = None
    if handover is not None:
        p, yaw = handover.pose(0.0)
        pw = T_wb[:3, :3] @ p + T_wb[:3, 3]
        inst = add_brick(b, handover.size, handover.colour, pw, (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)))
        hid = inst.id
        choices["handover"] = dataclasses.asdict(handover)
    _add_overview(b)
    model, data, g2i = b.compile()
    return World(b, model, data, g2i, choices, T_wb, b.T_world_cam.copy(), hid, bins)
