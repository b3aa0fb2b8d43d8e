"""The arm as articulated MuJoCo bodies whose geometry is exactly :func:`rapnet.arm.kinematics.fk`.

Chain (body names ``arm_*``; every body hangs off the one before):

- ``arm_base`` (fixed, at ``T_world_base``), the pedestal;
- ``arm_yaw``: hinge ``arm_j_base`` about the base z axis (angle = base joint);
- ``arm_rear``: hinge ``arm_j_rear`` about the yawed y axis at the shoulder, link along
  its +z (angle = rear arm, from the vertical, positive leans forward);
- ``arm_fore``: hinge ``arm_j_fore`` about y at the elbow, link along its +x; its hinge
  angle is ``forearm - rear_arm`` so the link's absolute angle below the horizontal is
  the forearm joint (the parallelogram, realised kinematically);
- ``arm_flange``: hinge ``arm_j_flange`` at the forearm's end with angle ``-forearm``,
  so the flange stays vertical whatever the two arm angles are; it carries the bracket
  ``tool.forward`` out and ``tool.down`` down;
- ``arm_cup``: hinge ``arm_j_wrist`` about the vertical at the tool point (angle = wrist),
  the suction cup; site ``arm_tool`` is the tool point, its frame the tool frame
  (x radial at zero wrist, z up). When the tool has a marker (``Tool.marker``), a matt
  magenta sphere ``arm_g_marker`` sits there (the hand-eye target; visual only).

The arm is driven kinematically (qpos written every step, gravity compensated, no
velocity), and none of its geoms collide: contacts are detected geometrically by the
simulation (see :mod:`rapnet.sim.cell`), as a real arm's bricks would simply be pushed.
"""

from __future__ import annotations

import numpy as np

from rapnet.arm.kinematics import ArmModel, Tool

__all__ = ["ARM_JOINTS", "CUP_FACE_RADIUS_M", "MARKER_RGB", "add_arm", "arm_qpos"]

#: MuJoCo hinge names in chain order.
ARM_JOINTS = ("arm_j_base", "arm_j_rear", "arm_j_fore", "arm_j_flange", "arm_j_wrist")
#: Radius of the suction cup's face (its lip), metres.
CUP_FACE_RADIUS_M = 0.006
_FACE_HALF_M = 0.0015
#: Colour of the hand-eye marker (0..1 RGB): a saturated magenta no Lego brick of the palette has.
MARKER_RGB = (0.85, 0.05, 0.75)


def arm_qpos(q) -> np.ndarray:
    """The five MuJoCo hinge angles (5,) of joint angles ``q`` = (base, rear, fore, wrist)."""
    b, rear, fore, wrist = (float(v) for v in np.asarray(q, np.float64).reshape(4))
    return np.array([b, rear, fore - rear, -fore, wrist])


def _link(body, name, size, pos, mat, kind="box", quat=(1, 0, 0, 0)) -> None:
    from rapnet.render.gl import import_mujoco

    mujoco = import_mujoco()

    gtype = getattr(mujoco.mjtGeom, f"mjGEOM_{kind.upper()}")
    body.add_geom(name=name, type=gtype, size=[float(v) for v in size] + [0.0] * (3 - len(size)),
                  pos=[float(v) for v in pos], quat=[float(v) for v in quat], material=mat,
                  contype=0, conaffinity=0, mass=0.05)


_Y_AXIS_QUAT = (np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0)   # a cylinder's axis along y


def add_arm(b, arm: ArmModel, tool: Tool, T_world_base: np.ndarray) -> dict:
    """Add the arm to the SceneBuilder ``b``'s spec at ``T_world_base``; returns a description.

    Args:
        b: a :class:`rapnet.render.scene.SceneBuilder` (its spec and materials are used).
        arm: the arm's geometry (metres).
        tool: the tool whose point the ``arm_tool`` site marks.
        T_world_base: 4x4 pose of the base frame in the world.
    """
    from rapnet.render.rig import rotation_to_quat

    from rapnet.render.gl import import_mujoco

    mujoco = import_mujoco()

    dark = b.weak_material((0.12, 0.13, 0.15), specular=0.3, shininess=0.5)
    light = b.weak_material((0.85, 0.86, 0.88), specular=0.5, shininess=0.6)
    rubber = b.weak_material((0.05, 0.05, 0.05), specular=0.1, shininess=0.2)
    H, L1, L2 = arm.shoulder_height, arm.rear_arm, arm.forearm
    T = np.asarray(T_world_base, np.float64)
    base = b.spec.worldbody.add_body(name="arm_base", pos=T[:3, 3].tolist(), quat=rotation_to_quat(T[:3, :3]).tolist())
    _link(base, "arm_g_pedestal", (0.079, 0.079, 0.018), (0, 0, 0.018), dark)

    def hinge(body, name, axis):
        body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis), damping=0.0, armature=0.0)
        body.gravcomp = 1.0

    yaw = base.add_body(name="arm_yaw", pos=[0, 0, 0])
    hinge(yaw, "arm_j_base", (0, 0, 1))
    _link(yaw, "arm_g_column", (0.055, (H - 0.036) / 2), (0, 0, 0.036 + (H - 0.036) / 2), light, "cylinder")
    _link(yaw, "arm_g_shoulder", (0.03, 0.045), (0, 0, H), dark, "cylinder", _Y_AXIS_QUAT)
    rear = yaw.add_body(name="arm_rear", pos=[0, 0, H])
    hinge(rear, "arm_j_rear", (0, 1, 0))
    _link(rear, "arm_g_rear", (0.014, 0.028, L1 / 2), (0, 0, L1 / 2), light)
    _link(rear, "arm_g_elbow", (0.016, 0.032), (0, 0, L1), dark, "cylinder", _Y_AXIS_QUAT)
    fore = rear.add_body(name="arm_fore", pos=[0, 0, L1])
    hinge(fore, "arm_j_fore", (0, 1, 0))
    _link(fore, "arm_g_fore", (L2 / 2, 0.02, 0.011), (L2 / 2, 0, 0), light)
    flange = fore.add_body(name="arm_flange", pos=[L2, 0, 0])
    hinge(flange, "arm_j_flange", (0, 1, 0))
    f, d = tool.forward, tool.down
    _link(flange, "arm_g_flange", (0.018, 0.022, 0.02), (0.01, 0, -0.005), dark)
    if f > 0.02:
        _link(flange, "arm_g_bracket", ((f - 0.01) / 2, 0.012, 0.006), ((f + 0.01) / 2, 0, -0.012), dark)
    cup = flange.add_body(name="arm_cup", pos=[f, 0, -d])
    hinge(cup, "arm_j_wrist", (0, 0, 1))
    col = max(d - 0.012 - 2 * _FACE_HALF_M, 0.002)
    _link(cup, "arm_g_servo", (0.014, 0.012), (0, 0, d - 0.012), dark, "cylinder")
    _link(cup, "arm_g_stem", (0.0035, col / 2), (0, 0, 2 * _FACE_HALF_M + col / 2), light, "cylinder")
    _link(cup, "arm_g_cup", (CUP_FACE_RADIUS_M, _FACE_HALF_M), (0, 0, _FACE_HALF_M), rubber, "cylinder")
    cup.add_site(name="arm_tool", pos=[0, 0, 0], size=[0.002, 0, 0])
    if tool.marker is not None:
        paint = b.weak_material(MARKER_RGB, specular=0.05, shininess=0.1)
        b.spec.material(paint).emission = 0.25       # a little self-lit: bright in any scene light
        _link(cup, "arm_g_marker", (tool.marker_radius,), tool.marker, paint, "sphere")
    return {"links_m": {"shoulder_height": H, "rear_arm": L1, "forearm": L2},
            "tool_m": {"forward": f, "down": d},
            "marker_m": None if tool.marker is None else {"offset": list(tool.marker), "radius": tool.marker_radius},
            "base_in_world": T[:3, 3].round(6).tolist()}
