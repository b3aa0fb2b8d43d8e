"""Reading YAML mapping files (configs, presets, camera_info) without executing anything."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Type

import yaml

from rapnet.errors import RapnetError

__all__ = ["read_yaml_mapping", "MAX_YAML_BYTES"]

MAX_YAML_BYTES = 1 << 20
"""Largest YAML file read (configs and camera files are a few kB)."""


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
        error: unreadable, not UTF-8, larger than :data:`MAX_YAML_BYTES`, not valid YAML,
            or not a mapping at the top level.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_YAML_BYTES:
            raise error(f"{p}: {size} bytes is too large for a YAML settings file (limit {MAX_YAML_BYTES})")
        text = p.read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise error(f"cannot read {p}: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not a text file (byte {exc.start} is not UTF-8); expected YAML") from exc
    try:
        data = yaml.safe_load(text)
    except (yaml.YAMLError, ValueError, TypeError, RecursionError) as exc:
        # ValueError: e.g. an impossible date (2001-13-01); RecursionError: absurd nesting
        what = str(exc).replace("\n", " ")
        raise error(f"{p}: not valid YAML ({what})") from exc
    if data is None and empty_ok:
        return {}
    if not isinstance(data, dict):
        raise error(f"{p}: expected {what} at the top level, got {type(data).__name__}")
    return data
