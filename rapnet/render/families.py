"""The ``flying`` family, FlyingThings-like: random primitives, convex hulls, blobs and tori
with random textures at log-uniform depths in front of a large textured, tilted
background; and the object and rotation helpers the ``rooms`` family shares
(rapnet.render.rooms; the ``bin`` family lives in rapnet.render.bin).
"""

from __future__ import annotations

import numpy as np

from rapnet.render.config import FlyingConfig
from rapnet.render.rig import look_at
from rapnet.render.scene import SceneBuilder, random_rotation

__all__ = ["build_flying", "random_object", "yaw_quat", "axis_quat", "quat_mul"]

_PRIMS = ("box", "sphere", "cylinder", "capsule", "ellipsoid", "mesh", "blob", "torus")


def yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def axis_quat(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * a])


def random_object(b: SceneBuilder, pos, scale: float, quat, cls_prefix: str = "", weak_p: float = 0.1) -> None:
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
    bq = axis_quat(axis if np.linalg.norm(axis) > 1e-6 else (1, 0, 0), tilt)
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
        random_object(b, R @ p_cam, scale, random_rotation(rng), weak_p=cfg.weak_texture_p)
    b.random_lights(centre=R @ np.array([0, 0, 1.0]), radius=2.0, n_range=(1, 4), ambient=(0.25, 0.6),
                    directional_p=0.7)
    return {"objects": n, "background": {"depth_m": round(float(zb), 5), "tilt_deg": round(float(np.degrees(tilt)), 4)}}


def quat_mul(a, b) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
