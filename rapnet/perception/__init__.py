"""Perception: find bricks in the left rectified image, track them, locate them in 3D."""

from rapnet.perception.types import Detection, Detector, Status, Target, class_name, parse_class_name

__all__ = ["Detection", "Detector", "Status", "Target", "class_name", "parse_class_name"]
