"""The ``flying`` and ``rooms`` families (the ``bin`` family lives in rapnet.render.bin).

* ``flying``: FlyingThings-like: random primitives and convex meshes with random textures
  at log-uniform depths in front of a large textured, tilted background.
* ``rooms``: a room (floor, walls, ceiling) with tables, shelves, boxes, boards leaning
  at slants, clutter on the surfaces, weakly textured paint and specular tops, and often a
  near surface or object in front of the camera (large disparities, plain planes).
"""

from __future__ import annotations

import numpy as np

from rapnet.render.config import FlyingConfig, RoomsConfig
from rapnet.render.rig import look_at
from rapnet.render.scene import SceneBuilder, random_rotation

__all__ = ["build_flying", "build_rooms"]

_PRIMS = ("box", "sphere", "cylinder", "capsule", "ellipsoid", "mesh", "blob", "torus")


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _axis_quat(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * a])


def _random_object(b: SceneBuilder, pos, scale: float, quat, cls_prefix: str = "", weak_p: float = 0.1) -> None:
    """A textured primitive or convex mesh of about ``scale`` metres across."""
    rng = b.rng
    kind = str(rng.choice(_PRIMS))
    s = scale / 2 * rng.uniform(0.3, 1.0, 3)
    if rng.random() < weak_p:
        mat = b.weak_material(specular=rng.uniform(0, 1))
    else:
        mat = b.random_material(cube=True)
    inst = b.add_instance(f"{cls_prefix}{kind}", pos, quat, colour="random", size_m=(2 * s).tolist())
    if kind == "mesh":
        pts = rng.standard_normal((int(rng.integers(8, 40)), 3)) * s / 2
        b.add_geom(inst, "mesh", (), mat, mesh=b.add_hull_mesh(pts), collide=False)
    elif kind in ("blob", "torus"):
        from rapnet.render.meshes import blob_mesh, torus_mesh

        verts, faces, info = (blob_mesh if kind == "blob" else torus_mesh)(rng, float(s.max()))
        inst.info.update(info)
        b.add_geom(inst, "mesh", (), mat, mesh=b.add_surface_mesh(verts, faces), collide=False)
    else:
        size = {"sphere": s[:1], "cylinder": s[:2], "capsule": s[:2], "box": s, "ellipsoid": s}[kind]
        b.add_geom(inst, kind, size, mat, collide=False)


def build_flying(b: SceneBuilder, cfg: FlyingConfig) -> dict:
    """Fill ``b`` with a flying-objects scene; returns the choices made."""
    rng, rig = b.rng, b.rig
    T = look_at((0, 0, 0), (0, 1, 0), up=(0, 0, 1))  # camera at the origin looking along +y
    b.set_camera(T)
    R = T[:3, :3]
    tan_h = (rig.width / 2) / rig.focal_px
    tan_v = (rig.height / 2) / rig.focal_px
    zb = rng.uniform(*cfg.background_depth_m)
    tilt = np.radians(rng.uniform(*cfg.background_tilt_deg))
    axis = rng.standard_normal(3)
    axis[1] = 0.0
    bq = _axis_quat(axis if np.linalg.norm(axis) > 1e-6 else (1, 0, 0), tilt)
    half = zb * max(tan_h, tan_v) * 3.0 / max(np.cos(tilt), 0.3)
    bg = b.add_instance("background", R @ np.array([0, 0, zb]), bq, colour="random", size_m=(2 * half, 0.02, 2 * half))
    b.add_geom(bg, "box", (half, 0.01, half), b.material(b.texture(cube=False), texrepeat=(rng.uniform(1, 4),) * 2))
    n = int(rng.integers(cfg.objects[0], cfg.objects[1] + 1))
    lz = np.log(cfg.depth_m)
    for _ in range(n):
        z = float(np.exp(rng.uniform(*lz)))
        u, v = rng.uniform(-1.1, 1.1), rng.uniform(-1.1, 1.1)
        p_cam = np.array([u * tan_h * z, v * tan_v * z, z])
        scale = 2 * tan_h * z * rng.uniform(*cfg.size_fraction)
        _random_object(b, R @ p_cam, scale, random_rotation(rng), weak_p=cfg.weak_texture_p)
    b.random_lights(centre=R @ np.array([0, 0, 1.0]), radius=2.0, n_range=(1, 4), ambient=(0.25, 0.6),
                    directional_p=0.7)
    return {"objects": n, "background": {"depth_m": round(float(zb), 5), "tilt_deg": round(float(np.degrees(tilt)), 4)}}


def _surface_material(b: SceneBuilder, cfg: RoomsConfig, repeat: float) -> str:
    rng = b.rng
    spec = rng.uniform(0.5, 1.0) if rng.random() < cfg.specular_p else rng.uniform(0.0, 0.3)
    shin = rng.uniform(0.5, 1.0) if spec > 0.5 else rng.uniform(0.05, 0.5)
    if rng.random() < cfg.weak_texture_p:
        return b.weak_material(specular=spec, shininess=shin)
    tint = rng.uniform(0.75, 1.0, 3)
    return b.material(b.pooled_texture(cube=False), rgba=(*tint, 1.0), specular=spec, shininess=shin,
                      texrepeat=(repeat, repeat))


def _box(b: SceneBuilder, cls: str, centre, half, yaw: float, mat: str, quat=None) -> None:
    q = _yaw_quat(yaw) if quat is None else quat
    inst = b.add_instance(cls, centre, q, colour="random", size_m=(2 * np.asarray(half)).tolist())
    b.add_geom(inst, "box", half, mat)


def _table(b: SceneBuilder, cfg: RoomsConfig, xy, yaw: float, top_z: float, L: float, W: float) -> tuple:
    rng = b.rng
    mat = _surface_material(b, cfg, rng.uniform(1, 3))
    th = rng.uniform(0.02, 0.05)
    inst = b.add_instance("table", (xy[0], xy[1], top_z - th / 2), _yaw_quat(yaw), colour="random", size_m=(L, W, top_z))
    b.add_geom(inst, "box", (L / 2, W / 2, th / 2), mat)
    leg_mat = b.random_material(cube=True)
    for sx in (-1, 1):
        for sy in (-1, 1):
            b.add_geom(inst, "box", (0.02, 0.02, (top_z - th) / 2), leg_mat,
                       pos=(sx * (L / 2 - 0.04), sy * (W / 2 - 0.04), -(top_z - th / 2) / 2 - th / 4))
    return (xy, yaw, top_z, L, W)


def _clutter_on(b: SceneBuilder, surf: tuple, n: int, weak_p: float) -> None:
    rng = b.rng
    (x0, y0), yaw, top, L, W = surf
    c, s = np.cos(yaw), np.sin(yaw)
    for _ in range(n):
        size = rng.uniform(0.03, min(0.25, 0.5 * min(L, W)))
        lx, ly = rng.uniform(-L / 2 + size / 2, L / 2 - size / 2), rng.uniform(-W / 2 + size / 2, W / 2 - size / 2)
        p = (x0 + c * lx - s * ly, y0 + s * lx + c * ly, top + size / 2)
        _random_object(b, p, size, _yaw_quat(rng.uniform(0, 2 * np.pi)), "clutter_", weak_p)


def build_rooms(b: SceneBuilder, cfg: RoomsConfig) -> dict:
    """Fill ``b`` with an indoor-like room; returns the choices made."""
    rng = b.rng
    Lx, Ly = rng.uniform(*cfg.room_size_m, 2)
    Hr = rng.uniform(*cfg.room_height_m)
    floor = b.add_instance("floor", (0, 0, 0), colour="random", size_m=(Lx, Ly, 0))
    b.add_geom(floor, "plane", (Lx / 2, Ly / 2, 0.05), _surface_material(b, cfg, rng.uniform(2, 10)))
    wall_t = 0.05
    for cls, centre, half in (
        ("wall", (Lx / 2 + wall_t, 0, Hr / 2), (wall_t, Ly / 2 + 2 * wall_t, Hr / 2)),
        ("wall", (-Lx / 2 - wall_t, 0, Hr / 2), (wall_t, Ly / 2 + 2 * wall_t, Hr / 2)),
        ("wall", (0, Ly / 2 + wall_t, Hr / 2), (Lx / 2, wall_t, Hr / 2)),
        ("wall", (0, -Ly / 2 - wall_t, Hr / 2), (Lx / 2, wall_t, Hr / 2)),
        ("ceiling", (0, 0, Hr + wall_t), (Lx / 2 + 2 * wall_t, Ly / 2 + 2 * wall_t, wall_t)),
    ):
        _box(b, cls, centre, half, 0.0, _surface_material(b, cfg, rng.uniform(1, 6)))
    # camera inside the room
    cam_xy = np.array([rng.uniform(-Lx / 2 + 0.4, Lx / 2 - 0.4), rng.uniform(-Ly / 2 + 0.4, Ly / 2 - 0.4)])
    cam_h = rng.uniform(*cfg.camera_height_m)
    yaw = rng.uniform(0, 2 * np.pi)
    pitch = np.radians(rng.uniform(*cfg.camera_pitch_deg))
    fwd = np.array([np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch), -np.sin(pitch)])
    eye = np.array([cam_xy[0], cam_xy[1], cam_h])
    b.set_camera(look_at(eye, eye + fwd, up=(0, 0, 1)))
    flat = np.array([np.cos(yaw), np.sin(yaw)])
    surfaces = []
    choices = {"room_m": [round(float(v), 4) for v in (Lx, Ly, Hr)], "camera": {
        "pos": [round(float(v), 5) for v in eye], "yaw_deg": round(float(np.degrees(yaw)), 4),
        "pitch_deg": round(float(np.degrees(pitch)), 4)}}

    def spot(dmin, dmax):  # a floor point in front of the camera, roughly in view
        d = rng.uniform(dmin, dmax)
        side = np.array([-flat[1], flat[0]]) * rng.uniform(-0.6, 0.6) * d
        p = cam_xy + flat * d + side
        return np.clip(p, [-Lx / 2 + 0.3, -Ly / 2 + 0.3], [Lx / 2 - 0.3, Ly / 2 - 0.3])

    near = rng.random() < cfg.near_surface_p
    n_tables = int(rng.integers(cfg.tables[0], cfg.tables[1] + 1))
    for k in range(n_tables + int(near)):
        L, W = rng.uniform(0.6, 1.6), rng.uniform(0.4, 0.9)
        if near and k == 0:  # a table top near and below the camera: large slanted plane in view
            top = max(0.2, cam_h - rng.uniform(0.12, 0.5))
            xy = spot(0.3, 0.7)
        else:
            top, xy = rng.uniform(0.4, 0.9), spot(0.6, 3.0)
        surfaces.append(_table(b, cfg, xy, rng.uniform(0, np.pi), top, L, W))
    for _ in range(int(rng.integers(cfg.shelves[0], cfg.shelves[1] + 1))):
        xy, syaw = spot(0.8, 3.5), rng.uniform(0, np.pi)
        L, D, Hs = rng.uniform(0.6, 1.5), rng.uniform(0.25, 0.45), rng.uniform(0.8, 2.0)
        mat = _surface_material(b, cfg, rng.uniform(1, 3))
        n_boards = int(rng.integers(2, 6))
        for i in range(n_boards):
            z = Hs * (i + 0.5) / n_boards
            _box(b, "shelf", (xy[0], xy[1], z), (L / 2, D / 2, 0.012), syaw, mat)
            surfaces.append((xy, syaw, z + 0.012, L, D))
        for sx in (-1, 1):
            off = np.array([np.cos(syaw), np.sin(syaw)]) * sx * L / 2
            _box(b, "shelf", (xy[0] + off[0], xy[1] + off[1], Hs / 2), (0.012, D / 2, Hs / 2), syaw, mat)
    for _ in range(int(rng.integers(cfg.boxes[0], cfg.boxes[1] + 1))):
        half = rng.uniform(0.08, 0.4, 3)
        xy, byaw = spot(0.5, 4.0), rng.uniform(0, np.pi)
        _box(b, "box", (xy[0], xy[1], half[2]), half, byaw, _surface_material(b, cfg, rng.uniform(1, 2)))
        surfaces.append((xy, byaw, 2 * half[2], 2 * half[0], 2 * half[1]))
    for _ in range(int(rng.integers(cfg.boards[0], cfg.boards[1] + 1))):  # slanted planes
        xy, byaw = spot(0.5, 3.0), rng.uniform(0, 2 * np.pi)
        half = (rng.uniform(0.2, 0.7), 0.01, rng.uniform(0.3, 0.9))
        lean = rng.uniform(np.radians(10), np.radians(70))
        q = _quat_mul(_yaw_quat(byaw), _axis_quat((1, 0, 0), lean))
        _box(b, "board", (xy[0], xy[1], half[2] * np.cos(lean)), half, 0.0, _surface_material(b, cfg, 2.0), quat=q)
    n_clutter = int(rng.integers(cfg.clutter[0], cfg.clutter[1] + 1))
    floor_surf = (tuple(cam_xy + flat * 1.5), yaw, 0.0, 2.5, 2.5)
    for _ in range(n_clutter):
        surf = surfaces[int(rng.integers(len(surfaces)))] if surfaces and rng.random() < 0.7 else floor_surf
        _clutter_on(b, surf, 1, cfg.weak_texture_p)
    near_obj = rng.random() < cfg.near_object_p
    if near_obj:  # something close to the lens: disparities towards 150 px
        z = rng.uniform(0.16, 0.4)
        R = b.T_world_cam[:3, :3]
        p = eye + R @ np.array([rng.uniform(-0.5, 0.5) * z, rng.uniform(-0.4, 0.4) * z, z])
        _random_object(b, p, rng.uniform(0.03, 0.12), random_rotation(rng), "near_", cfg.weak_texture_p)
    b.random_lights(centre=(cam_xy[0], cam_xy[1], 0.5), radius=max(1.0, Hr - 0.5), n_range=(1, 4),
                    bounds=(np.array([-Lx / 2 + 0.1, -Ly / 2 + 0.1, 0.3]), np.array([Lx / 2 - 0.1, Ly / 2 - 0.1, Hr - 0.1])))
    choices.update(tables=n_tables, near_surface=bool(near), near_object=bool(near_obj), clutter=n_clutter,
                   surfaces=len(surfaces))
    return choices


def _quat_mul(a, b) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
