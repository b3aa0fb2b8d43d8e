"""Typed errors of rapnet.

Every error raised on bad input is a :class:`RapnetError`, so a caller (the CLI, a pick
loop) can catch one type and show its message. Messages name what was expected and what
arrived, and where there is one, what to do about it.
"""

from __future__ import annotations

__all__ = [
    "RapnetError",
    "ShapeError",
    "ValueRangeError",
    "FormatError",
    "CalibrationError",
    "ConfigError",
    "DatasetError",
    "RenderError",
    "ModelError",
    "UnreachableError",
    "NotConnectedError",
]


class RapnetError(Exception):
    """Base class of every error rapnet raises on purpose."""


class ShapeError(RapnetError, ValueError):
    """An array has the wrong shape, dtype or size (e.g. left and right images differ)."""


class ValueRangeError(RapnetError, ValueError):
    """A value is outside what is allowed (NaN in an image, a disparity range that does
    not fit the image, a negative window size)."""


class FormatError(RapnetError, ValueError):
    """A file is unreadable, truncated or not in the format its name promises."""


class CalibrationError(RapnetError, ValueError):
    """A calibration is missing, inconsistent, or for another image size."""


class ConfigError(RapnetError, ValueError):
    """A configuration or preset is unknown, has unknown keys or bad values."""


class DatasetError(RapnetError, ValueError):
    """A dataset folder has the wrong layout or lacks ground truth."""


class RenderError(RapnetError, RuntimeError):
    """Rendering failed (no OpenGL context, impossible scene)."""


class ModelError(RapnetError, ValueError):
    """A model file or checkpoint is truncated, corrupt or for another preset."""


class UnreachableError(RapnetError, ValueError):
    """An arm target lies outside the workspace or the joint limits."""


class NotConnectedError(RapnetError, RuntimeError):
    """A device (arm, camera) is used while not connected, or went away."""
