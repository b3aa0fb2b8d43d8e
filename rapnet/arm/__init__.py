"""The arm back end: kinematics with limits, hand-eye, planning, drivers (sim, Dobot)."""

from rapnet.arm.kinematics import ArmModel, check_joints, fk, ik, load_arm

__all__ = ["ArmModel", "check_joints", "fk", "ik", "load_arm"]
