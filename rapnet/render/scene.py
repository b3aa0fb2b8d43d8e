"""Scene description and its MuJoCo model: instances, textures, materials, lights, rig.

A family (bin, flying, rooms) fills a :class:`SceneBuilder` with instances (each a body
with one or more geoms, a class, a colour and a size); the builder compiles them into an
``MjModel`` with two fixed cameras, ``left`` and ``right``, placed from ``T_world_cam``.
Geoms are named ``i<instance>_<k>`` so the segmentation pass maps back to instances.
Every random choice the builder makes is appended to ``self.choices`` (JSON-ready).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rapnet.render.gl import import_mujoco
from rapnet.render.rig import RenderRig, cv_to_mujoco_quat, rotation_to_quat
from rapnet.render.textures import random_texture, weak_texture

__all__ = ["Instance", "SceneBuilder", "random_rotation", "quat_to_matrix"]

#: Depth-buffer range (metres; extent fixed at 1 so znear/zfar are metric).
ZNEAR_M = 0.03
ZFAR_M = 60.0


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random unit quaternion (w, x, y, z)."""
    q = rng.standard_normal(4)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def quat_to_matrix(q) -> np.ndarray:
    w, x, y, z = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


@dataclass
class Instance:
    """One object of the scene (a MuJoCo body)."""

    id: int
    cls: str
    colour: str
    rgb: tuple[float, float, float]
    size_m: list[float]
    body: object = field(repr=False, default=None)
    free: bool = False
    info: dict = field(default_factory=dict)


class SceneBuilder:
    """Collects a scene and compiles it to MuJoCo.

    Args:
        rng: the sample's generator (all draws go through it).
        rig: the rendered rig.
        tex_size: side of the square textures in texels.
    """

    def __init__(self, rng: np.random.Generator, rig: RenderRig, tex_size: int = 256) -> None:
        self.mujoco = import_mujoco()
        self.rng = rng
        self.rig = rig
        self.tex_size = int(tex_size)
        self.spec = self.mujoco.MjSpec()
        self._setup_spec()
        self.instances: list[Instance] = []
        self.textures: list[dict] = []
        self.lights: list[dict] = []
        self.materials: list[dict] = []
        self.choices: dict = {}
        self.T_world_cam = np.eye(4)
        self.cache: dict = {}  # per-scene reuse (e.g. one material per brick colour)
        self._n_mat = 0
        # textures are shared: each scene draws a pool, objects pick from it (with their own
        # tint, specular and scale); texture upload dominates the per-scene GPU set-up
        self.pool_size = int(rng.integers(6, 16))
        self._pool: dict = {True: [], False: []}

    def _setup_spec(self) -> None:
        s, mj = self.spec, self.mujoco
        s.stat.extent = 1.0
        s.stat.center = [0.0, 0.0, 0.0]
        s.visual.map.znear = ZNEAR_M
        s.visual.map.zfar = ZFAR_M
        s.visual.global_.offwidth = 2 * max(self.rig.width, 16)  # room for 2x2 supersampled colour
        s.visual.global_.offheight = 2 * max(self.rig.height, 16)
        s.visual.quality.offsamples = 0  # no MSAA: colour, depth and ids sample pixel centres
        s.visual.quality.shadowsize = 1024
        s.visual.headlight.active = 0
        s.option.timestep = 0.002
        s.option.integrator = mj.mjtIntegrator.mjINT_IMPLICITFAST
        s.compiler.autolimits = True

    # ----------------------------------------------------------------- appearance
    def texture(self, kind: str | None = None, weights: dict | None = None, cube: bool = False,
                colour=None, size: int | None = None) -> str:
        """Add a random texture; returns its name. ``kind='weak'`` with ``colour`` gives plain paint."""
        from rapnet.render.textures import make_texture

        if kind == "weak":
            img, info = weak_texture(self.rng, size or self.tex_size, colour)
            img = np.clip(np.rint(img), 0, 255).astype(np.uint8)
            info = dict(info, kind="weak")
        elif kind is not None:
            img, info = make_texture(kind, self.rng, self.tex_size)
        else:
            img, info = random_texture(self.rng, self.tex_size, weights)
        name = f"tex{len(self.textures)}"
        mj = self.mujoco
        t = self.spec.add_texture(name=name, type=mj.mjtTexture.mjTEXTURE_CUBE if cube else mj.mjtTexture.mjTEXTURE_2D,
                                  width=img.shape[1], height=img.shape[0], nchannel=3)
        t.data = np.ascontiguousarray(img).tobytes()
        self.textures.append(dict(info, name=name, cube=cube))
        return name

    def material(self, texture: str | None, rgba=(1, 1, 1, 1), specular: float | None = None,
                 shininess: float | None = None, texrepeat=(1.0, 1.0), reflectance: float = 0.0) -> str:
        """Add a material (random specular/shininess when None); returns its name."""
        rng = self.rng
        name = f"mat{self._n_mat}"
        self._n_mat += 1
        m = self.spec.add_material(name=name)
        if texture is not None:
            m.textures[self.mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture
            m.texuniform = True
            m.texrepeat = [float(texrepeat[0]), float(texrepeat[1])]
        m.rgba = [float(v) for v in rgba]
        m.specular = float(rng.uniform(0.0, 0.8) if specular is None else specular)
        m.shininess = float(rng.uniform(0.05, 1.0) if shininess is None else shininess)
        m.reflectance = float(reflectance)
        self.materials.append({"name": name, "texture": texture, "rgba": [round(float(v), 5) for v in rgba],
                               "specular": round(m.specular, 5), "shininess": round(m.shininess, 5),
                               "texrepeat": [round(float(v), 4) for v in texrepeat] if texture else None})
        return name

    def pooled_texture(self, cube: bool = True) -> str:
        """A texture of the scene's pool: new until the pool is full, then a random member."""
        pool = self._pool[bool(cube)]
        if len(pool) < self.pool_size:
            pool.append(self.texture(cube=cube))
            return pool[-1]
        return pool[int(self.rng.integers(len(pool)))]

    def weak(self) -> str:
        """The scene's near-uniform light texture; a material's rgba gives it its colour."""
        if "weak" not in self.cache:
            self.cache["weak"] = self.texture("weak", colour=np.full(3, 255.0 * self.rng.uniform(0.88, 0.97)))
        return self.cache["weak"]

    def weak_material(self, rgb=None, specular: float | None = None, shininess: float | None = None) -> str:
        """Plain paint of colour ``rgb`` (0..1, random when None)."""
        rgb = self.rng.uniform(0.05, 1.0, 3) if rgb is None else np.clip(np.asarray(rgb, float), 0.0, 1.0)
        return self.material(self.weak(), rgba=(*rgb, 1.0), specular=specular, shininess=shininess)

    def random_material(self, cube: bool = True, texrepeat=(1.0, 1.0)) -> str:
        """A material on a pooled texture with a random light tint."""
        tint = self.rng.uniform(0.75, 1.0, 3)
        return self.material(self.pooled_texture(cube), rgba=(*tint, 1.0), texrepeat=texrepeat)

    # ------------------------------------------------------------------- geometry
    def add_instance(self, cls: str, pos, quat=(1, 0, 0, 0), free: bool = False, colour: str = "",
                     rgb=(1.0, 1.0, 1.0), size_m=(), info: dict | None = None) -> Instance:
        """A new body (optionally with a free joint) for one object instance."""
        inst_id = len(self.instances) + 1  # 0 = nothing
        body = self.spec.worldbody.add_body(name=f"b{inst_id}", pos=[float(v) for v in pos],
                                            quat=[float(v) for v in quat])
        if free:
            body.add_freejoint()
        inst = Instance(inst_id, cls, colour, tuple(float(c) for c in rgb), [float(v) for v in size_m],
                        body, free, info or {})
        inst.info["n_geoms"] = 0
        self.instances.append(inst)
        return inst

    def add_geom(self, inst: Instance, type_: str, size, material: str, pos=(0, 0, 0), quat=(1, 0, 0, 0),
                 collide: bool = True, mesh: str | None = None, mass: float | None = None,
                 group: int = 0) -> None:
        """Add a geom (``box``, ``sphere``, ``cylinder``, ``capsule``, ``ellipsoid``, ``plane``, ``mesh``).

        ``group`` 3 makes a collision-only geom: MuJoCo's default options do not draw it.
        """
        mj = self.mujoco
        gtype = getattr(mj.mjtGeom, f"mjGEOM_{type_.upper()}")
        k = inst.info["n_geoms"]
        inst.info["n_geoms"] = k + 1
        inst.info.setdefault("materials", [])
        if material not in inst.info["materials"]:
            inst.info["materials"].append(material)
        kw = dict(name=f"i{inst.id}_{k}", type=gtype, size=[float(v) for v in size] + [0.0] * (3 - len(size)),
                  material=material, pos=[float(v) for v in pos], quat=[float(v) for v in quat], group=int(group))
        if not collide:
            kw.update(contype=0, conaffinity=0)
        if mesh is not None:
            kw["meshname"] = mesh
        if mass is not None:
            kw["mass"] = float(mass)
        inst.body.add_geom(**kw)

    def add_hull_mesh(self, points: np.ndarray) -> str:
        """A convex-hull mesh of ``points`` (N, 3) metres; returns its name."""
        name = f"mesh{len(self.spec.meshes)}"
        mesh = self.spec.add_mesh(name=name)
        mesh.uservert = np.asarray(points, np.float64).ravel().tolist()
        return name

    def add_surface_mesh(self, vertices: np.ndarray, faces: np.ndarray) -> str:
        """A (possibly non-convex) rendered mesh: vertices (N, 3) metres, faces (M, 3) CCW outward."""
        name = f"mesh{len(self.spec.meshes)}"
        mesh = self.spec.add_mesh(name=name)
        mesh.uservert = np.asarray(vertices, np.float64).ravel().tolist()
        mesh.userface = np.asarray(faces, np.int32).ravel().tolist()
        return name

    def add_light(self, pos, direction, diffuse: float, specular: float, directional: bool,
                  castshadow: bool, ambient: float = 0.0, cutoff: float = 60.0, exponent: float = 1.0) -> None:
        mj = self.mujoco
        kw = dict(pos=[float(v) for v in pos], dir=[float(v) for v in direction],
                  diffuse=[float(diffuse)] * 3, specular=[float(specular)] * 3,
                  ambient=[float(ambient)] * 3, castshadow=bool(castshadow), cutoff=float(cutoff), exponent=float(exponent),
                  attenuation=[1.0, 0.0, 0.0])
        kw["type"] = mj.mjtLightType.mjLIGHT_DIRECTIONAL if directional else mj.mjtLightType.mjLIGHT_SPOT
        self.spec.worldbody.add_light(**kw)
        self.lights.append({"pos": [round(float(v), 5) for v in pos], "dir": [round(float(v), 5) for v in direction],
                            "diffuse": round(float(diffuse), 4), "specular": round(float(specular), 4),
                            "ambient": round(float(ambient), 4), "directional": bool(directional),
                            "castshadow": bool(castshadow)})

    def random_lights(self, centre, radius: float, n_range=(1, 4), shadow_p: float = 0.4, bounds=None,
                      ambient=(0.15, 0.45), directional_p: float = 0.4) -> None:
        """1..n lights above ``centre`` at distance ~``radius``; at most one casts shadows.

        ``bounds`` = (low (3,), high (3,)) keeps the lights inside a box (a room).
        """
        rng = self.rng
        n = int(rng.integers(n_range[0], n_range[1] + 1))
        total = rng.uniform(0.7, 1.4)
        shadow_at = int(rng.integers(n)) if rng.random() < shadow_p else -1
        amb = float(rng.uniform(*ambient))
        for k in range(n):
            az, el = rng.uniform(0, 2 * np.pi), rng.uniform(np.radians(25), np.radians(85))
            d = radius * rng.uniform(0.8, 2.0)
            pos = np.asarray(centre) + d * np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)])
            if bounds is not None:
                pos = np.clip(pos, bounds[0], bounds[1])
            direction = np.asarray(centre) + rng.normal(0, 0.2 * radius, 3) - pos
            directional = bool(rng.random() < directional_p)
            # shadows only from spot lights: MuJoCo's directional shadow box (shadowclip x extent)
            # leaves a room-sized scene entirely in shadow
            self.add_light(pos, direction / np.linalg.norm(direction), diffuse=total / n * rng.uniform(0.6, 1.4),
                           specular=rng.uniform(0.0, 0.6), directional=directional,
                           castshadow=(k == shadow_at and not directional), ambient=amb / n, cutoff=float(rng.uniform(50, 90)),
                           exponent=float(rng.uniform(0.0, 3.0)))

    # --------------------------------------------------------------------- compile
    def set_camera(self, T_world_cam: np.ndarray) -> None:
        """Place the rig: left camera at ``T_world_cam`` (OpenCV), right at +baseline along x."""
        self.T_world_cam = np.asarray(T_world_cam, np.float64).copy()

    def compile(self):
        """Add the two cameras and compile; returns (model, data, geom_to_instance (ngeom,) int)."""
        mj = self.mujoco
        R, t = self.T_world_cam[:3, :3], self.T_world_cam[:3, 3]
        quat = cv_to_mujoco_quat(R)
        for name, offset in (("left", 0.0), ("right", self.rig.baseline_m)):
            self.spec.worldbody.add_camera(name=name, pos=(t + offset * R[:, 0]).tolist(), quat=quat.tolist(),
                                           fovy=self.rig.fovy_deg)
        model = self.spec.compile()
        data = mj.MjData(model)
        g2i = np.zeros(model.ngeom, np.int32)
        for g in range(model.ngeom):
            name = mj.mj_id2name(model, mj.mjtObj.mjOBJ_GEOM, g) or ""
            if name.startswith("i") and "_" in name:
                g2i[g] = int(name[1:name.index("_")])
        return model, data, g2i

    def object_list(self, model, data) -> list[dict]:
        """Instances with their 6-D pose in the LEFT camera frame (OpenCV), after physics."""
        T_cam_world = np.linalg.inv(self.T_world_cam)
        out = []
        for inst in self.instances:
            bid = self.mujoco.mj_name2id(model, self.mujoco.mjtObj.mjOBJ_BODY, f"b{inst.id}")
            R_wb = data.xmat[bid].reshape(3, 3)
            p_wb = data.xpos[bid]
            R_cb = T_cam_world[:3, :3] @ R_wb
            p_cb = T_cam_world[:3, :3] @ p_wb + T_cam_world[:3, 3]
            info = {k: v for k, v in inst.info.items() if k != "n_geoms"}
            out.append({"id": inst.id, "class": inst.cls, "colour": inst.colour,
                        "rgb": [round(c, 4) for c in inst.rgb], "size_m": [round(v, 6) for v in inst.size_m],
                        "t_cam_m": [round(float(v), 7) for v in p_cb],
                        "R_cam": [[round(float(v), 7) for v in row] for row in R_cb],
                        "quat_cam_wxyz": [round(float(v), 7) for v in rotation_to_quat(R_cb)],
                        **info})
        return out
