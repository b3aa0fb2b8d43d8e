"""Reading YAML mapping files (configs, presets, camera_info) without executing anything."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Type

import yaml

from rapnet.errors import RapnetError

__all__ = ["read_yaml_mapping"]


def read_yaml_mapping(path: str | os.PathLike, error: Type[RapnetError], what: str = "a mapping",
                      empty_ok: bool = False) -> dict:
    """The top-level mapping of a YAML file, read with ``yaml.safe_load``.

    Args:
        path: the file (its existence is the caller's check: some callers fall back to
            defaults, others name the missing file their own way).
        error: the error type to raise (ConfigError for configs, FormatError for data files).
        what: how the message names the expected content, e.g. "a stereo preset mapping".
        empty_ok: an empty file reads as ``{}`` instead of an error.

    Raises:
        error: not valid YAML, or not a mapping at the top level.
    """
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise error(f"{p}: not valid YAML ({exc})") from exc
    if data is None and empty_ok:
        return {}
    if not isinstance(data, dict):
        raise error(f"{p}: expected {what} at the top level, got {type(data).__name__}")
    return data
