"""The ``bin`` family: a tray of Lego-like bricks (with studs) and distractors, dropped
with MuJoCo physics and left to settle, seen by the rig from above.

Brick dimensions are Lego's (:mod:`rapnet.bricks`). Only the brick body collides; studs are
visual (cheap physics).
"""

from __future__ import annotations

import numpy as np

from rapnet.bricks import BRICK_H_M, PITCH_M, STUD_D_M, STUD_H_M, body_m, studs
from rapnet.errors import RenderError
from rapnet.render.config import BinConfig
from rapnet.render.rig import RenderRig, look_at, project
from rapnet.render.scene import SceneBuilder, random_rotation

__all__ = ["LEGO_PALETTE", "PITCH_M", "BRICK_H_M", "STUD_D_M", "STUD_H_M", "brick_dims", "add_brick", "build_bin"]

#: Lego colours (name -> sRGB 0..255), from the common palette of current bricks.
LEGO_PALETTE = {
    "white": (242, 243, 242), "black": (27, 42, 52), "bright_red": (201, 26, 9),
    "bright_blue": (0, 85, 191), "bright_yellow": (242, 205, 55), "dark_green": (35, 120, 65),
    "bright_green": (75, 159, 74), "orange": (254, 138, 24), "reddish_brown": (88, 42, 18),
    "light_bluish_grey": (160, 165, 169), "dark_bluish_grey": (108, 110, 104), "tan": (228, 205, 158),
    "medium_azure": (54, 174, 191), "lime": (187, 233, 11), "dark_red": (114, 14, 15),
    "bright_pink": (228, 173, 200), "medium_lavender": (172, 120, 186), "dark_tan": (149, 138, 115),
    "sand_blue": (112, 129, 154), "dark_blue": (10, 52, 99),
}


def brick_dims(size: str) -> tuple[int, int, np.ndarray]:
    """Studs (nx, ny) and body full size (3,) metres of a brick named ``'2x4'`` etc."""
    nx, ny = studs(size)
    return nx, ny, np.array(body_m(size))


def _add_brick(b: SceneBuilder, size: str, colour: str, pos, quat):
    rng = b.rng
    nx, ny, full = brick_dims(size)
    rgb = np.asarray(LEGO_PALETTE[colour], np.float64)
    key = f"brick_{colour}"
    if key not in b.cache:  # one plastic per colour and scene
        b.cache[key] = b.weak_material(rgb / 255.0 * rng.uniform(0.92, 1.08), specular=rng.uniform(0.3, 0.9),
                                       shininess=rng.uniform(0.4, 1.0))
    mat = b.cache[key]
    inst = b.add_instance(f"brick_{ny}x{nx}", pos, quat, free=True, colour=colour, rgb=tuple(rgb / 255),
                          size_m=full.tolist(), info={"studs_xy": [nx, ny]})  # long side along body x
    b.add_geom(inst, "box", full / 2, mat, mass=float(np.prod(full) * 550.0))
    r, hh = STUD_D_M / 2, STUD_H_M / 2
    for i in range(nx):
        for j in range(ny):
            x = (i - (nx - 1) / 2) * PITCH_M
            y = (j - (ny - 1) / 2) * PITCH_M
            b.add_geom(inst, "cylinder", (r, hh), mat, pos=(x, y, full[2] / 2 + hh), collide=False, mass=1e-5)
    return inst


def add_brick(b: SceneBuilder, size: str, colour: str, pos, quat=(1, 0, 0, 0)):
    """Add one brick (body + studs) of ``size`` ('2x4') and Lego ``colour`` at ``pos``, ``quat``
    (world); returns its :class:`~rapnet.render.scene.Instance` (long side along body x)."""
    if colour not in LEGO_PALETTE:
        raise RenderError(f"unknown brick colour {colour!r}; known: {', '.join(sorted(LEGO_PALETTE))}")
    return _add_brick(b, size, colour, pos, quat)


def _add_distractor(b: SceneBuilder, pos, quat) -> None:
    rng = b.rng
    kind = str(rng.choice(["sphere", "cylinder", "capsule", "box", "ellipsoid"]))
    s = rng.uniform(0.004, 0.015, 3)
    mat = b.random_material(cube=True)
    inst = b.add_instance(f"distractor_{kind}", pos, quat, free=True, colour="random",
                          size_m=(2 * s).tolist())
    size = {"sphere": s[:1], "cylinder": s[:2], "capsule": s[:2], "box": s, "ellipsoid": s}[kind]
    b.add_geom(inst, kind, size, mat, mass=float(np.prod(2 * s) * 800.0))


def _tray(b: SceneBuilder, L: float, W: float, H: float, t: float, texture_p: float = 0.5) -> np.ndarray:
    """Add the tray (inner L x W, walls H high, t thick, textured with probability ``texture_p``) on the
    table; returns its 8 rim corners."""
    rng = b.rng
    if rng.random() < 1.0 - texture_p:  # one draw either way: the scene's other draws do not move
        mat = b.weak_material(specular=rng.uniform(0, 0.5))
    else:
        mat = b.material(b.texture(cube=False), texrepeat=(rng.uniform(2, 12),) * 2)
    tray = b.add_instance("tray", (0, 0, 0), colour="random", size_m=(L + 2 * t, W + 2 * t, H + t))
    b.add_geom(tray, "box", ((L + 2 * t) / 2, (W + 2 * t) / 2, t / 2), mat, pos=(0, 0, t / 2), collide=False)
    for sx in (-1, 1):
        b.add_geom(tray, "box", (t / 2, W / 2 + t, H / 2), mat, pos=(sx * (L / 2 + t / 2), 0, t + H / 2), collide=False)
    for sy in (-1, 1):
        b.add_geom(tray, "box", (L / 2, t / 2, H / 2), mat, pos=(0, sy * (W / 2 + t / 2), t + H / 2), collide=False)
    # thick, invisible collision slabs (group 3): fast small bricks cannot tunnel through 6 mm walls
    c, hc = 0.04, H + 0.1
    b.add_geom(tray, "box", (L / 2 + c, W / 2 + c, c / 2), mat, pos=(0, 0, t - c / 2), group=3)
    for sx in (-1, 1):
        b.add_geom(tray, "box", (c / 2, W / 2 + c, hc / 2), mat, pos=(sx * (L / 2 + c / 2), 0, t + hc / 2), group=3)
    for sy in (-1, 1):
        b.add_geom(tray, "box", (L / 2 + c, c / 2, hc / 2), mat, pos=(0, sy * (W / 2 + c / 2), t + hc / 2), group=3)
    xs, ys = (L / 2 + t) * np.array([-1, 1]), (W / 2 + t) * np.array([-1, 1])
    return np.array([[x, y, z] for x in xs for y in ys for z in (0.0, t + H)])


def _camera(b: SceneBuilder, cfg: BinConfig, floor_z: float, corners: np.ndarray) -> dict:
    rng, rig = b.rng, b.rig
    for attempt in range(cfg.view_tries):
        h = rng.uniform(*cfg.camera_height_m)
        tilt = np.radians(rng.uniform(*cfg.camera_tilt_deg))
        yaw = np.radians(rng.uniform(*cfg.camera_yaw_deg))
        target = np.array([*rng.uniform(-cfg.target_jitter_m, cfg.target_jitter_m, 2), floor_z])
        fwd = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        eye = target + h * np.array([-np.tan(tilt) * fwd[0], -np.tan(tilt) * fwd[1], 1.0])
        T = look_at(eye, target, up=fwd + np.array([0, 0, 1e-3]))
        if _in_view(rig, T, corners, cfg.view_margin_px):
            b.set_camera(T)
            return {"height_m": round(float(h), 6), "tilt_deg": round(float(np.degrees(tilt)), 4),
                    "yaw_deg": round(float(np.degrees(yaw)), 4), "target": [round(float(v), 6) for v in target],
                    "view_tries": attempt + 1}
    raise RenderError(
        f"tray out of view: no camera pose in {cfg.view_tries} tries (height {list(cfg.camera_height_m)} m, "
        f"tilt {list(cfg.camera_tilt_deg)} deg) sees the whole tray in both {rig.width}x{rig.height} views; "
        f"raise camera_height_m or shrink the tray"
    )


def _in_view(rig: RenderRig, T, corners, margin: float) -> bool:
    for right in (False, True):
        uvz = project(rig, T, corners, right=right)
        if not (np.all(uvz[:, 2] > 0) and np.all(uvz[:, 0] >= margin) and np.all(uvz[:, 0] <= rig.width - 1 - margin)
                and np.all(uvz[:, 1] >= margin) and np.all(uvz[:, 1] <= rig.height - 1 - margin)):
            return False
    return True


def _drop_positions(rng: np.random.Generator, radii: np.ndarray, L: float, W: float, z0: float) -> list:
    """Non-overlapping start positions (bounding spheres) in layers above the tray floor."""
    centres = np.zeros((len(radii), 3))
    z = z0
    for k, r in enumerate(radii):
        for _ in range(200):
            p = np.array([rng.uniform(-L / 2 + r, L / 2 - r) if L > 2 * r else 0.0,
                          rng.uniform(-W / 2 + r, W / 2 - r) if W > 2 * r else 0.0, z + r])
            if np.all(np.linalg.norm(centres[:k] - p, axis=1) > r + radii[:k]):
                break
            z += 0.1 * r
        centres[k] = p
    return list(centres)


def build_bin(b: SceneBuilder, cfg: BinConfig) -> dict:
    """Fill ``b`` with a bin scene (bodies at their drop poses); returns the choices made."""
    rng = b.rng
    b.spec.option.timestep = float(cfg.physics_timestep_s)
    b.spec.visual.quality.numslices = 12  # studs are ~6 px across: 12 facets halve the render time
    L, W = rng.uniform(*cfg.tray_length_m), rng.uniform(*cfg.tray_width_m)
    H, t = rng.uniform(*cfg.tray_wall_m), 0.006
    table = b.add_instance("table", (0, 0, 0), colour="random", size_m=(2.0, 2.0, 0.0))
    b.add_geom(table, "plane", (1.0, 1.0, 0.05), b.material(b.texture(cube=False), texrepeat=(rng.uniform(3, 20),) * 2))
    corners = _tray(b, L, W, H, t, cfg.tray_texture_p)
    cam = _camera(b, cfg, t, corners)
    n_bricks = int(rng.integers(cfg.bricks[0], cfg.bricks[1] + 1))
    n_dis = int(rng.integers(cfg.distractors[0], cfg.distractors[1] + 1))
    sizes = [str(rng.choice(list(cfg.brick_sizes))) for _ in range(n_bricks)]
    colours = [str(rng.choice(sorted(LEGO_PALETTE))) for _ in range(n_bricks)]
    radii = np.array([np.linalg.norm(brick_dims(s)[2] + [0, 0, STUD_H_M]) / 2 for s in sizes] + [0.015] * n_dis)
    pos = _drop_positions(rng, radii, L, W, t + 0.002)
    for k in range(n_bricks):
        _add_brick(b, sizes[k], colours[k], pos[k], random_rotation(rng))
    for k in range(n_dis):
        _add_distractor(b, pos[n_bricks + k], random_rotation(rng))
    b.random_lights(centre=(0, 0, t), radius=0.6)
    return {"tray": {"inner_length_m": round(float(L), 6), "inner_width_m": round(float(W), 6),
                     "wall_m": round(float(H), 6)}, "camera": cam, "bricks": n_bricks, "distractors": n_dis}


def settle(model, data, steps: int) -> dict:
    """Run ``steps`` physics steps; returns the final max body speed (m/s) and contacts."""
    from rapnet.render.gl import import_mujoco

    mujoco = import_mujoco()

    for _ in range(int(steps)):
        mujoco.mj_step(model, data)
    speed = float(np.abs(data.qvel).max()) if model.nv else 0.0
    return {"steps": int(steps), "max_qvel": round(speed, 5), "contacts": int(data.ncon)}
