"""The ``rooms`` family: indoor-like scenes with large slanted planes.

A room (floor, four walls, ceiling) with tables, shelves, boxes and boards leaning at
slants, clutter on their surfaces, weakly textured paint and specular tops, and often a
near table top or object in front of the camera (large disparities, plain planes):
crowded near objects alone teach a network little about the planes of real rooms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rapnet.render.config import RoomsConfig
from rapnet.render.families import axis_quat, quat_mul, random_object, yaw_quat
from rapnet.render.rig import look_at
from rapnet.render.scene import SceneBuilder, random_rotation

__all__ = ["build_rooms"]


@dataclass
class _Room:
    Lx: float
    Ly: float
    Hr: float
    cam_xy: np.ndarray = None
    cam_h: float = 0.0
    yaw: float = 0.0
    eye: np.ndarray = None

    @property
    def flat(self) -> np.ndarray:
        return np.array([np.cos(self.yaw), np.sin(self.yaw)])

    def spot(self, rng: np.random.Generator, dmin: float, dmax: float) -> np.ndarray:
        """A floor point in front of the camera, roughly in view, inside the room."""
        d = rng.uniform(dmin, dmax)
        f = self.flat
        side = np.array([-f[1], f[0]]) * rng.uniform(-0.6, 0.6) * d
        p = self.cam_xy + f * d + side
        return np.clip(p, [-self.Lx / 2 + 0.3, -self.Ly / 2 + 0.3], [self.Lx / 2 - 0.3, self.Ly / 2 - 0.3])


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
    q = yaw_quat(yaw) if quat is None else quat
    inst = b.add_instance(cls, centre, q, colour="random", size_m=(2 * np.asarray(half)).tolist())
    b.add_geom(inst, "box", half, mat)


def _table(b: SceneBuilder, cfg: RoomsConfig, xy, yaw: float, top_z: float, L: float, W: float) -> tuple:
    rng = b.rng
    mat = _surface_material(b, cfg, rng.uniform(1, 3))
    th = rng.uniform(0.02, 0.05)
    inst = b.add_instance("table", (xy[0], xy[1], top_z - th / 2), yaw_quat(yaw), colour="random", size_m=(L, W, top_z))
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
        random_object(b, p, size, yaw_quat(rng.uniform(0, 2 * np.pi)), "clutter_", weak_p)


def _shell(b: SceneBuilder, cfg: RoomsConfig) -> _Room:
    rng = b.rng
    Lx, Ly = rng.uniform(*cfg.room_size_m, 2)
    Hr = rng.uniform(*cfg.room_height_m)
    floor = b.add_instance("floor", (0, 0, 0), colour="random", size_m=(Lx, Ly, 0))
    b.add_geom(floor, "plane", (Lx / 2, Ly / 2, 0.05), _surface_material(b, cfg, rng.uniform(2, 10)))
    t = 0.05
    for cls, centre, half in (
        ("wall", (Lx / 2 + t, 0, Hr / 2), (t, Ly / 2 + 2 * t, Hr / 2)),
        ("wall", (-Lx / 2 - t, 0, Hr / 2), (t, Ly / 2 + 2 * t, Hr / 2)),
        ("wall", (0, Ly / 2 + t, Hr / 2), (Lx / 2, t, Hr / 2)),
        ("wall", (0, -Ly / 2 - t, Hr / 2), (Lx / 2, t, Hr / 2)),
        ("ceiling", (0, 0, Hr + t), (Lx / 2 + 2 * t, Ly / 2 + 2 * t, t)),
    ):
        _box(b, cls, centre, half, 0.0, _surface_material(b, cfg, rng.uniform(1, 6)))
    return _Room(float(Lx), float(Ly), float(Hr))


def _camera(b: SceneBuilder, cfg: RoomsConfig, room: _Room) -> dict:
    rng = b.rng
    room.cam_xy = np.array([rng.uniform(-room.Lx / 2 + 0.4, room.Lx / 2 - 0.4),
                            rng.uniform(-room.Ly / 2 + 0.4, room.Ly / 2 - 0.4)])
    room.cam_h = rng.uniform(*cfg.camera_height_m)
    room.yaw = rng.uniform(0, 2 * np.pi)
    pitch = np.radians(rng.uniform(*cfg.camera_pitch_deg))
    fwd = np.array([np.cos(room.yaw) * np.cos(pitch), np.sin(room.yaw) * np.cos(pitch), -np.sin(pitch)])
    room.eye = np.array([room.cam_xy[0], room.cam_xy[1], room.cam_h])
    b.set_camera(look_at(room.eye, room.eye + fwd, up=(0, 0, 1)))
    return {"pos": [round(float(v), 5) for v in room.eye], "yaw_deg": round(float(np.degrees(room.yaw)), 4),
            "pitch_deg": round(float(np.degrees(pitch)), 4)}


def _tables(b: SceneBuilder, cfg: RoomsConfig, room: _Room, surfaces: list) -> tuple[int, bool]:
    rng = b.rng
    near = rng.random() < cfg.near_surface_p
    n_tables = int(rng.integers(cfg.tables[0], cfg.tables[1] + 1))
    for k in range(n_tables + int(near)):
        L, W = rng.uniform(0.6, 1.6), rng.uniform(0.4, 0.9)
        if near and k == 0:  # a table top near and below the camera: large slanted plane in view
            top = max(0.2, room.cam_h - rng.uniform(0.12, 0.5))
            xy = room.spot(rng, 0.3, 0.7)
        else:
            top, xy = rng.uniform(0.4, 0.9), room.spot(rng, 0.6, 3.0)
        surfaces.append(_table(b, cfg, xy, rng.uniform(0, np.pi), top, L, W))
    return n_tables, bool(near)


def _shelves_boxes_boards(b: SceneBuilder, cfg: RoomsConfig, room: _Room, surfaces: list) -> None:
    rng = b.rng
    for _ in range(int(rng.integers(cfg.shelves[0], cfg.shelves[1] + 1))):
        xy, syaw = room.spot(rng, 0.8, 3.5), rng.uniform(0, np.pi)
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
        xy, byaw = room.spot(rng, 0.5, 4.0), rng.uniform(0, np.pi)
        _box(b, "box", (xy[0], xy[1], half[2]), half, byaw, _surface_material(b, cfg, rng.uniform(1, 2)))
        surfaces.append((xy, byaw, 2 * half[2], 2 * half[0], 2 * half[1]))
    for _ in range(int(rng.integers(cfg.boards[0], cfg.boards[1] + 1))):  # slanted planes
        xy, byaw = room.spot(rng, 0.5, 3.0), rng.uniform(0, 2 * np.pi)
        half = (rng.uniform(0.2, 0.7), 0.01, rng.uniform(0.3, 0.9))
        lean = rng.uniform(np.radians(10), np.radians(70))
        q = quat_mul(yaw_quat(byaw), axis_quat((1, 0, 0), lean))
        _box(b, "board", (xy[0], xy[1], half[2] * np.cos(lean)), half, 0.0, _surface_material(b, cfg, 2.0), quat=q)


def build_rooms(b: SceneBuilder, cfg: RoomsConfig) -> dict:
    """Fill ``b`` with an indoor-like room; returns the choices made."""
    rng = b.rng
    room = _shell(b, cfg)
    choices = {"room_m": [round(v, 4) for v in (room.Lx, room.Ly, room.Hr)], "camera": _camera(b, cfg, room)}
    surfaces: list = []
    n_tables, near = _tables(b, cfg, room, surfaces)
    _shelves_boxes_boards(b, cfg, room, surfaces)
    n_clutter = int(rng.integers(cfg.clutter[0], cfg.clutter[1] + 1))
    floor_surf = (tuple(room.cam_xy + room.flat * 1.5), room.yaw, 0.0, 2.5, 2.5)
    for _ in range(n_clutter):
        surf = surfaces[int(rng.integers(len(surfaces)))] if surfaces and rng.random() < 0.7 else floor_surf
        _clutter_on(b, surf, 1, cfg.weak_texture_p)
    near_obj = rng.random() < cfg.near_object_p
    if near_obj:  # something close to the lens: disparities towards 150 px
        z = rng.uniform(0.16, 0.4)
        R = b.T_world_cam[:3, :3]
        p = room.eye + R @ np.array([rng.uniform(-0.5, 0.5) * z, rng.uniform(-0.4, 0.4) * z, z])
        random_object(b, p, rng.uniform(0.03, 0.12), random_rotation(rng), "near_", cfg.weak_texture_p)
    lo = np.array([-room.Lx / 2 + 0.1, -room.Ly / 2 + 0.1, 0.3])
    hi = np.array([room.Lx / 2 - 0.1, room.Ly / 2 - 0.1, room.Hr - 0.1])
    b.random_lights(centre=(room.cam_xy[0], room.cam_xy[1], 0.5), radius=max(1.0, room.Hr - 0.5), n_range=(1, 4),
                    bounds=(lo, hi))
    choices.update(tables=n_tables, near_surface=near, near_object=bool(near_obj), clutter=n_clutter,
                   surfaces=len(surfaces))
    return choices
