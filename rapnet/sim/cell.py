"""The simulated work cell: physics, the kinematic arm, suction/gripper attach, cameras, truth.

:class:`SimCell` owns one MuJoCo world (:func:`rapnet.sim.world.build_world`). The arm is
kinematic: :meth:`SimCell.set_arm` places it, :meth:`SimCell.step` advances physics (held
bricks follow the tool, released ones fall). :meth:`SimCell.capture` gives what the fixed
cameras see (BGR uint8, rectified); :meth:`SimCell.truth` the true poses, for scoring only.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from rapnet.arm.cell import Cell, load_cell
from rapnet.arm.kinematics import fk
from rapnet.errors import ConfigError, ShapeError
from rapnet.sim.arm_body import ARM_JOINTS, arm_qpos
from rapnet.sim.truth import TrueObject, make_true_object
from rapnet.sim.world import HandoverPath, build_world, default_sim_cell_path, load_cell_scene

__all__ = ["SimCell", "TruthViews", "SUCTION_TOL_M", "GRIP_TOL_M", "CONTACT_TOL_M"]

#: A brick attaches to the suction cup when its body is at most this far from the cup's face.
SUCTION_TOL_M = 0.003
#: A brick attaches to the closing gripper when its centre is at most this far from the tool point.
GRIP_TOL_M = 0.012
#: The tool pressing this deep into the tray, a bin or the table is a collision.
CONTACT_TOL_M = 0.001


@dataclass
class TruthViews:
    """Ground-truth images of the left camera (scoring only).

    Attributes:
        left_rgb: uint8 (H, W, 3) RGB, clean (no camera effects).
        depth: float32 (H, W) z metres, +inf where nothing.
        masks: uint16 (H, W) instance ids (:attr:`TrueObject.id`), 0 = none.
        arm: bool (H, W), pixels where the arm is seen.
    """

    left_rgb: np.ndarray
    depth: np.ndarray
    masks: np.ndarray
    arm: np.ndarray


def _quat(R: np.ndarray) -> np.ndarray:
    from rapnet.render.rig import rotation_to_quat

    return rotation_to_quat(R)


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class SimCell:
    """A simulated work cell: the bin, the arm, the sorting bins and the fixed stereo mount.

    Args:
        cell: a :class:`~rapnet.arm.cell.Cell` or a path to a cell config (default
            ``configs/arm/cell_sim.yaml``). ``sim.cell`` (what a pick loop uses) keeps the
            cell's own fixed ``T_base_cam`` (e.g. one from ``rapnet arm handeye --sim``) and
            takes the simulated mount's true one only where the cell has none.
        scene: a bin scene config file (default ``configs/scenes/bin_cell.yaml``) or a
            :class:`~rapnet.render.config.BinConfig`; the tray size always comes from the cell.
        rig: the :class:`~rapnet.render.rig.RenderRig` (default: the bundled 640x480 rig).
        seed: seeds the scene (textures, lights, bricks, camera noise).
        bricks: exactly this many bricks (default: the scene config's range).
        tool: the arm's tool (its point is the cup tip), default the arm's default tool.
        handover: a brick on a scripted path in the air (:class:`HandoverPath`), or None.
        settle: run the scene config's physics steps (the bricks come to rest) now.
    """

    def __init__(self, cell: Cell | str | os.PathLike | None = None, scene=None, rig=None, *, seed: int = 0,
                 bricks: Optional[int] = None, tool: Optional[str] = None,
                 handover: Optional[HandoverPath] = None, settle: bool = True) -> None:
        from rapnet.render.config import BinConfig
        from rapnet.render.gl import import_mujoco
        from rapnet.render.rig import default_rig_path, load_rig
        from rapnet.render.sample import sample_rng
        from rapnet.render.sensor import draw_sensor

        mujoco = import_mujoco()   # the OpenGL backend is chosen before mujoco loads

        self._mj = mujoco
        cell = cell if isinstance(cell, Cell) else load_cell(default_sim_cell_path() if cell is None else cell)
        self.rig = rig if rig is not None else load_rig(default_rig_path())
        self.tool_name = tool or cell.arm.default_tool
        self.tool = cell.arm.tool(self.tool_name)
        cfg = scene if isinstance(scene, BinConfig) else load_cell_scene(cell, scene, bricks)
        if isinstance(scene, BinConfig):
            cfg = dataclasses.replace(cfg, tray_length_m=(float(cell.tray_inner[0]),) * 2,
                                      tray_width_m=(float(cell.tray_inner[1]),) * 2)
        self.scene_config = cfg
        self.world = w = build_world(cell, cfg, self.rig, seed, self.tool, handover)
        self.model, self.data = w.model, w.data
        self.T_world_base = w.T_world_base
        self.T_base_world = np.linalg.inv(w.T_world_base)
        self.T_world_cam = w.T_world_cam
        self._T_base_cam_true = self.T_base_world @ w.T_world_cam
        given = cell.T_base_cam if cell.camera_mount == "fixed" else None
        #: the cell as the pick loop sees it: its own T_base_cam, else the simulated mount's
        self.cell = dataclasses.replace(cell, camera_mount="fixed",
                                        T_base_cam=self._T_base_cam_true.copy() if given is None else given.copy())
        self.handover = handover
        self._index()
        self.arm_q = np.asarray(cell.view_pose, np.float64).copy()
        self.arm_qd = np.zeros(4)
        self._held: Optional[tuple[int, np.ndarray]] = None
        self._scripted = handover is not None
        self._sensor = draw_sensor(sample_rng(seed, 1), cfg.sensor)
        self._frame = 0
        self._renderer = None
        self._sync()
        if settle:
            self.step(cfg.physics_steps)

    def _index(self) -> None:
        """Addresses of the arm joints, the loose bodies, the tool and the static geoms."""
        mujoco = self._mj
        m = self.model
        self._arm_qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in ARM_JOINTS])
        self._arm_dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in ARM_JOINTS])
        self._inst = {i.id: i for i in self.world.builder.instances if i.free}
        self._adr = {}
        for k, inst in self._inst.items():
            j = m.body(f"b{k}").jntadr[0]
            self._adr[k] = (int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]), int(m.geom(f"i{k}_0").id))
        arm_bodies = {m.body(n).id for n in ("arm_cup", "arm_flange")}
        self._tool_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in arm_bodies]
        self._face = int(m.geom("arm_g_cup").id)
        self._hard = np.array([g for g in range(m.ngeom)
                               if m.body_weldid[m.geom_bodyid[g]] == 0 and m.geom_group[g] != 3], np.int64)
        self._hard_box = None  # world AABBs of the static geoms (planes: unbounded), on first use
        self._arm_geom = np.zeros(m.ngeom, bool)
        for g in range(m.ngeom):
            self._arm_geom[g] = (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or "").startswith("arm_")

    # ------------------------------------------------------------------ state
    @property
    def sim_time(self) -> float:
        """Simulated seconds since the world was built."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def T_base_cam(self) -> np.ndarray:
        """4x4 TRUE pose of the left rectified camera (OpenCV) in the base frame: for
        scoring a calibration; a pick loop uses ``sim.cell.T_base_cam``."""
        return self._T_base_cam_true.copy()

    def calibration_error(self) -> tuple[float, float]:
        """How far ``sim.cell.T_base_cam`` (what the pick loop believes) lies from the true
        mount: (rotation degrees, translation metres)."""
        from rapnet.arm.handeye import transform_error

        return transform_error(self.cell.T_base_cam, self._T_base_cam_true)

    @property
    def handover_id(self) -> Optional[int]:
        return self.world.handover_id

    def set_arm(self, q, qd=None) -> None:
        """Place the arm at joint angles ``q`` (4,) rad, moving at ``qd`` (4,) rad/s (default 0).

        No limits are checked here: :class:`rapnet.arm.sim.SimDriver` does (via its base class).
        """
        q = np.asarray(q, np.float64).reshape(-1)
        if q.shape != (4,) or not np.all(np.isfinite(q)):
            raise ShapeError(f"arm joints: expected 4 finite angles, got {q.tolist()}")
        self.arm_q = q.copy()
        self.arm_qd = np.zeros(4) if qd is None else np.asarray(qd, np.float64).reshape(4).copy()
        self._sync()

    def T_base_tool(self, q=None) -> np.ndarray:
        """4x4 tool frame in the base frame (tool point, z up, x along the tool yaw)."""
        p, yaw = fk(self.cell.arm, self.arm_q if q is None else q, tool=self.tool_name)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = _rz(yaw), p
        return T

    def tool_velocity(self) -> np.ndarray:
        """Linear velocity (3,) of the tool point, base frame, m/s (from ``arm_qd``)."""
        h = 1e-4
        p0 = fk(self.cell.arm, self.arm_q, tool=self.tool_name)[0]
        p1 = fk(self.cell.arm, self.arm_q + h * self.arm_qd, tool=self.tool_name)[0]
        return (p1 - p0) / h

    def _set_free(self, k: int, T_world: np.ndarray, v_world=(0, 0, 0), w_world=(0, 0, 0)) -> None:
        a, d, _ = self._adr[k]
        self.data.qpos[a:a + 3] = T_world[:3, 3]
        self.data.qpos[a + 3:a + 7] = _quat(T_world[:3, :3])
        self.data.qvel[d:d + 3] = v_world
        self.data.qvel[d + 3:d + 6] = T_world[:3, :3].T @ np.asarray(w_world, np.float64)  # body frame

    def _body_T_world(self, k: int) -> np.ndarray:
        a = self._adr[k][0]
        from rapnet.render.scene import quat_to_matrix

        T = np.eye(4)
        T[:3, :3], T[:3, 3] = quat_to_matrix(self.data.qpos[a + 3:a + 7]), self.data.qpos[a:a + 3]
        return T

    def _sync(self) -> None:
        """Write the kinematic state (arm, held brick, scripted brick) into the MuJoCo state."""
        self.data.qpos[self._arm_qadr] = arm_qpos(self.arm_q)
        self.data.qvel[self._arm_dof] = 0.0
        if self._held is not None:
            k, T_tool_obj = self._held
            v = self.T_world_base[:3, :3] @ self.tool_velocity()
            self._set_free(k, self.T_world_base @ self.T_base_tool() @ T_tool_obj, v)
        if self._scripted and (self._held is None or self._held[0] != self.handover_id):
            p, yaw = self.handover.pose(self.sim_time)
            v, wz = self.handover.velocity(self.sim_time)
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = _rz(yaw), p
            self._set_free(self.handover_id, self.T_world_base @ T, self.T_world_base[:3, :3] @ v, (0, 0, wz))

    def step(self, n: int = 1) -> None:
        """Advance physics by ``n`` steps (of :attr:`timestep` seconds), the arm where it is."""
        for _ in range(int(n)):
            self._sync()
            self._mj.mj_step(self.model, self.data)
        self._sync()

    # ------------------------------------------------------------- contacts, attach
    def tool_contacts(self, tol: float = CONTACT_TOL_M) -> list[str]:
        """Names of the static geoms (tray, bins, table) the tool presses into deeper than ``tol``."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_kinematics(m, d)
        if self._hard_box is None:
            lo, hi = [], []
            for h in self._hard:
                c, half = m.geom_aabb[h, :3], m.geom_aabb[h, 3:]
                R = d.geom_xmat[h].reshape(3, 3)
                w, e = d.geom_xpos[h] + R @ c, np.abs(R) @ half
                inf = m.geom_type[h] == mj.mjtGeom.mjGEOM_PLANE
                lo.append(np.full(3, -np.inf) if inf else w - e)
                hi.append(np.full(3, np.inf) if inf else w + e)
            self._hard_box = (np.array(lo), np.array(hi))
        r = m.geom_rbound[self._tool_geoms][:, None]
        t_lo = (d.geom_xpos[self._tool_geoms] - r).min(axis=0)
        t_hi = (d.geom_xpos[self._tool_geoms] + r).max(axis=0)
        near = self._hard[np.all((self._hard_box[0] <= t_hi) & (self._hard_box[1] >= t_lo), axis=1)]
        hit = []
        for h in near:
            if any(mj.mj_geomDistance(m, d, g, int(h), 0.01, None) < -tol for g in self._tool_geoms):
                body = mj.mj_id2name(m, mj.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[h])) or "world"
                inst = self.world.g2i[h]
                hit.append(self.world.builder.instances[inst - 1].cls if inst else body)
        return sorted(set(hit))

    def _candidate(self, kind: str) -> Optional[int]:
        mj, m, d = self._mj, self.model, self.data
        mj.mj_kinematics(m, d)
        best, best_d = None, math.inf
        tip = (self.T_world_base @ self.T_base_tool())[:3, 3]
        for k, (_, _, g) in self._adr.items():
            if np.linalg.norm(d.xpos[m.geom_bodyid[g]] - tip) > 0.06:   # farther than any brick reaches
                continue
            if kind == "suction":
                dist = mj.mj_geomDistance(m, d, self._face, g, SUCTION_TOL_M + 0.002, None)
                ok = dist <= SUCTION_TOL_M
            else:
                dist = float(np.linalg.norm(d.xpos[m.geom_bodyid[g]] - tip))
                ok = dist <= GRIP_TOL_M
            if ok and dist < best_d:
                best, best_d = k, dist
        return best

    def attach(self, kind: str = "suction") -> Optional[int]:
        """Attach the object under the cup (``'suction'``) or between the fingers
        (``'gripper'``) to the tool; returns its id, or None when nothing is there."""
        if kind not in ("suction", "gripper"):
            raise ConfigError(f"attach kind must be 'suction' or 'gripper', got {kind!r}")
        if self._held is not None:
            return self._held[0]
        k = self._candidate(kind)
        if k is not None:
            T_world_tool = self.T_world_base @ self.T_base_tool()
            self._held = (k, np.linalg.inv(T_world_tool) @ self._body_T_world(k))
            if k == self.handover_id:
                self._scripted = False
            self._sync()
        return k

    def release(self) -> Optional[int]:
        """Let go of the held object (it falls with the tool's velocity); returns its id or None."""
        if self._held is None:
            return None
        k = self._held[0]
        self._sync()
        self._held = None
        return k

    @property
    def held(self) -> Optional[int]:
        """Id of the object the tool holds, or None."""
        return None if self._held is None else self._held[0]

    # ------------------------------------------------------------------ cameras
    def _render(self):
        if self._renderer is None:
            from rapnet.render.renderer import StereoRenderer

            self._renderer = StereoRenderer(self.rig.width, self.rig.height)
        self._sync()
        return self._renderer

    def capture(self):
        """The stereo pair the fixed mount sees now, as a real rectified camera gives it.

        Returns:
            :class:`rapnet.types.StereoPair` of BGR uint8 (H, W, 3) images, ``rectified=True``,
            with the rig's rectified calibration; fresh sensor noise in every frame.
        """
        from rapnet.render.sensor import apply_sensor
        from rapnet.types import StereoPair

        views = self._render().render(self.model, self.data, segmentation=False)
        self._frame += 1
        out = []
        for rgb, cam in ((views.left_rgb, "left"), (views.right_rgb, "right")):
            s = dict(self._sensor[cam], noise_seed=int(self._sensor[cam]["noise_seed"] + 7919 * self._frame) % (2**31 - 1))
            out.append(np.ascontiguousarray(apply_sensor(rgb, s)[..., ::-1]))
        return StereoPair(out[0], out[1], rectified=True, calibration=self.rig.calibration())

    def truth_views(self) -> TruthViews:
        """Clean left image, depth, instance masks and arm pixels (scoring only)."""
        v = self._render().render(self.model, self.data, segmentation=True)
        g = np.maximum(v.left_geom, 0)
        masks = np.where(v.left_geom >= 0, self.world.g2i[g], 0).astype(np.uint16)
        arm = (v.left_geom >= 0) & self._arm_geom[g]
        return TruthViews(v.left_rgb, v.left_depth, masks, arm)

    def render_overview(self) -> np.ndarray:
        """BGR uint8 (H, W, 3) view of the whole cell from the free ``overview`` camera."""
        return np.ascontiguousarray(self._render().render_camera(self.model, self.data, "overview")[..., ::-1])

    # -------------------------------------------------------------------- truth
    def truth(self) -> list[TrueObject]:
        """Every loose object (bricks, distractors, the handover brick) with its true pose in
        the base frame and its region; FOR SCORING ONLY (a pick loop uses the cameras)."""
        self._sync()
        out = []
        for k, inst in self._inst.items():
            T = self.T_base_world @ self._body_T_world(k)
            out.append(make_true_object(self.cell, inst, T, held=self.held == k,
                                        scripted=self._scripted and k == self.handover_id))
        return out

    def write_calibration(self, folder: str | os.PathLike) -> dict:
        """Write the simulated mount's calibration: ``rig.yaml`` (OpenCV YAML, rectified rig)
        and ``T_base_cam.yaml`` (4x4, key ``T``, what ``cell.yaml``'s ``T_base_cam`` points at)."""
        from rapnet.io import atomic_write_text, save_calibration

        d = Path(folder)
        d.mkdir(parents=True, exist_ok=True)
        save_calibration(d / "rig.yaml", self.rig.calibration())
        rows = ",\n    ".join("[" + ", ".join(f"{v: .9f}" for v in r) + "]" for r in self.T_base_cam)
        atomic_write_text(d / "T_base_cam.yaml",
                          "# Pose of the simulated fixed mount's left rectified camera (OpenCV: x right, y down,\n"
                          "# z forward) in the robot base frame, metres. Written by rapnet.sim.SimCell.write_calibration.\n"
                          f"T: [\n    {rows}]\n")
        return {"rig": d / "rig.yaml", "T_base_cam": d / "T_base_cam.yaml"}

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> "SimCell":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


