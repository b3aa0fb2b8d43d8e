"""Perception: find bricks in the left rectified image, track them, locate them in 3D.

Detectors are chosen by name (:func:`build_detector`: ``onnx:bricks``, the shipped
BrickNet, or ``onnx:/path/model.onnx`` for any model of the contract in
:mod:`rapnet.perception.onnx_detector`); :class:`rapnet.perception.track.MultiTracker`
follows their detections from frame to frame.
"""

from rapnet.perception.registry import build_detector, list_detectors, register_detector
from rapnet.perception.types import Detection, Detector, Status, Target, class_name, parse_class_name

__all__ = ["Detection", "Detector", "Status", "Target", "class_name", "parse_class_name",
           "build_detector", "list_detectors", "register_detector"]
