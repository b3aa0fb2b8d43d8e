"""The ``board`` family: a calibration checkerboard at a random pose before the rig.

The plate is white with black squares as separate thin boxes (exact corners, no texture
sampling in between); the background is a random textured wall. objects.json holds the
board's pose and its inner corners in the left camera frame (``corners_cam_m``, row by
row as cv2.findChessboardCorners orders a board of ``inner_corners`` = (columns, rows)).
With ``rapnet render --raw`` each sample also carries the distorted, misaligned views
and their true calibration: a ground-truth world for calibration and rectification.
"""

from __future__ import annotations

import numpy as np

from rapnet.errors import RenderError
from rapnet.render.config import BoardConfig
from rapnet.render.families import axis_quat
from rapnet.render.rig import project, rotation_to_quat
from rapnet.render.scene import SceneBuilder, quat_to_matrix

__all__ = ["build_board", "board_corners"]

_THICK = 0.002


def board_corners(cfg: BoardConfig) -> np.ndarray:
    """Inner corners (N, 3) in the board frame (metres, z = 0 on the front face), rows first."""
    nx, ny = cfg.inner_corners
    xs = (np.arange(nx) - (nx - 1) / 2) * cfg.square_m
    ys = (np.arange(ny) - (ny - 1) / 2) * cfg.square_m
    return np.array([[x, y, 0.0] for y in ys for x in xs])


def _pose(b: SceneBuilder, cfg: BoardConfig) -> tuple[np.ndarray, np.ndarray, dict]:
    """A board pose (R, t in the camera frame) whose corners both views see."""
    rng, rig = b.rng, b.rig
    corners = board_corners(cfg)
    half = np.array([(cfg.inner_corners[0] + 1) / 2, (cfg.inner_corners[1] + 1) / 2]) * cfg.square_m
    outline = np.array([[sx * half[0], sy * half[1], 0.0] for sx in (-1, 1) for sy in (-1, 1)])
    for attempt in range(cfg.view_tries):
        z = rng.uniform(*cfg.distance_m)
        t = np.array([rng.uniform(-0.25, 0.25) * z, rng.uniform(-0.2, 0.2) * z, z])
        axis = np.array([*rng.standard_normal(2), 0.0])
        tilt = np.radians(rng.uniform(*cfg.tilt_deg))
        spin = rng.uniform(-np.pi / 8, np.pi / 8)
        # board z axis points away from the camera (its front face, z = 0, looks at the lens)
        R = quat_to_matrix(axis_quat(axis if np.linalg.norm(axis) > 1e-9 else (1, 0, 0), tilt)) @ \
            quat_to_matrix(axis_quat((0, 0, 1), spin))
        pts = np.concatenate([corners, outline]) @ R.T + t
        if all(_inside(project(rig, np.eye(4), pts, right=r), rig, cfg.margin_px) for r in (False, True)):
            return R, t, {"distance_m": round(float(z), 5), "tilt_deg": round(float(np.degrees(tilt)), 4),
                          "spin_deg": round(float(np.degrees(spin)), 4), "view_tries": attempt + 1}
    raise RenderError(f"board out of view: no pose in {cfg.view_tries} tries shows the whole "
                      f"{cfg.inner_corners} board (square {cfg.square_m} m) in both views; move it farther")


def _inside(uvz: np.ndarray, rig, m: float) -> bool:
    return bool(np.all(uvz[:, 2] > 0) and np.all(uvz[:, 0] >= m) and np.all(uvz[:, 0] <= rig.width - 1 - m)
                and np.all(uvz[:, 1] >= m) and np.all(uvz[:, 1] <= rig.height - 1 - m))


def build_board(b: SceneBuilder, cfg: BoardConfig) -> dict:
    """Fill ``b`` with a checkerboard scene (world = left camera frame); returns the choices."""
    rng = b.rng
    b.set_camera(np.eye(4))
    R, t, pose = _pose(b, cfg)
    nx, ny = cfg.inner_corners
    sq = cfg.square_m
    white = b.material(None, rgba=(*(np.full(3, rng.uniform(0.75, 1.0))), 1.0), specular=rng.uniform(0, 0.3))
    black = b.material(None, rgba=(*(np.full(3, rng.uniform(0.0, 0.12))), 1.0), specular=rng.uniform(0, 0.3))
    corners_cam = board_corners(cfg) @ R.T + t
    inst = b.add_instance("checkerboard", t, rotation_to_quat(R), colour="black_white",
                          size_m=((nx + 1) * sq + 2 * sq, (ny + 1) * sq + 2 * sq, _THICK),
                          info={"inner_corners": [nx, ny], "square_m": sq,
                                "corners_cam_m": np.round(corners_cam, 7).tolist()})
    # black squares span z in [0, 0.1 mm] (their front faces carry the corners, z = 0); the
    # white plate lies 0.1 mm behind them so the depth test never mixes the two faces
    b.add_geom(inst, "box", (((nx + 1) / 2 + 1) * sq, ((ny + 1) / 2 + 1) * sq, _THICK / 2), white,
               pos=(0, 0, 1e-4 + _THICK / 2), collide=False)
    for i in range(nx + 1):
        for j in range(ny + 1):
            if (i + j) % 2 == 0:
                x, y = (i - nx / 2) * sq, (j - ny / 2) * sq
                b.add_geom(inst, "box", (sq / 2, sq / 2, 5e-5), black, pos=(x, y, 5e-5), collide=False)
    zb = float(t[2] + rng.uniform(0.3, 2.0))
    wall = b.add_instance("background", (0, 0, zb), colour="random", size_m=(20, 20, 0.02))
    b.add_geom(wall, "box", (10, 10, 0.01), b.material(b.texture(cube=False), texrepeat=(rng.uniform(2, 10),) * 2),
               pos=(0, 0, 0.01), collide=False)
    n = int(rng.integers(1, 4))  # lights around and above the camera (world = camera frame, y down)
    amb = rng.uniform(0.2, 0.5)
    for _ in range(n):
        pos = np.array([rng.uniform(-1.0, 1.0), rng.uniform(-1.0, -0.1), rng.uniform(-0.6, 0.2)])
        d = t - pos
        b.add_light(pos, d / np.linalg.norm(d), diffuse=rng.uniform(0.4, 0.9) / n, specular=rng.uniform(0, 0.4),
                    directional=bool(rng.random() < 0.5), castshadow=False, ambient=amb / n,
                    cutoff=float(rng.uniform(50, 90)), exponent=float(rng.uniform(0, 2)))
    return {"board": pose, "background_m": round(zb, 5)}
