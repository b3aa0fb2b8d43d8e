"""Frozen config dataclasses from plain mappings (parsed YAML), with unknown keys rejected.

The render, training and stereo configs all read a YAML mapping into a dataclass whose
``__post_init__`` validates the values; this is the one place that checks the mapping,
names unknown keys and builds nested sections.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping, Optional

from rapnet.errors import ConfigError

__all__ = ["build_dataclass"]


def build_dataclass(cls, raw: Any, where: str, sections: Optional[Mapping[str, Any]] = None,
                    tuples: bool = True, none_is_empty: bool = False):
    """``cls(**raw)`` after checking ``raw``.

    Args:
        cls: a dataclass type.
        raw: the mapping read from YAML.
        where: how errors name this mapping (a file, a section path).
        sections: key -> dataclass type of a nested mapping, or (type, its own sections),
            built the same way (their errors name ``where.key``).
        tuples: turn list values into tuples (frozen dataclasses hold tuples).
        none_is_empty: accept ``None`` (an empty YAML section) as ``{}``.

    Raises:
        ConfigError: not a mapping, unknown keys (listed with the allowed ones), or a
            value the dataclass rejects.
    """
    if raw is None and none_is_empty:
        raw = {}
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(raw).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(raw) - names)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(map(str, unknown))}; "
                          f"allowed: {', '.join(sorted(names))}")
    sections = sections or {}
    kwargs = {}
    for k, v in raw.items():
        if k in sections:
            sub, inner = sections[k] if isinstance(sections[k], tuple) else (sections[k], None)
            v = build_dataclass(sub, v, f"{where}.{k}", inner, tuples=tuples, none_is_empty=none_is_empty)
        elif tuples and isinstance(v, list):
            v = tuple(v)
        kwargs[k] = v
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from exc
