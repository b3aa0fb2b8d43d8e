"""Frozen config dataclasses from plain mappings (parsed YAML), with unknown keys rejected.

The render, training and stereo configs all read a YAML mapping into a dataclass whose
``__post_init__`` validates the values; this is the one place that checks the mapping,
names unknown keys and builds nested sections.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import reprlib
import types
import typing
from typing import Any, Mapping, Optional

from rapnet.errors import ConfigError, RapnetError

__all__ = ["config_errors", "build_dataclass", "show_value"]

_SHOW = reprlib.Repr()
_SHOW.maxstring, _SHOW.maxother, _SHOW.maxlist, _SHOW.maxdict, _SHOW.maxlevel = 40, 40, 4, 4, 2


def show_value(v: Any) -> str:
    """A short repr of a config value for messages (bounded even for huge or aliased YAML)."""
    return _SHOW.repr(v)


def _kind(hint: Any) -> str:
    return {int: "an integer", float: "a number", bool: "true or false", str: "text"}.get(hint, str(hint))


def _check_value(v: Any, hint: Any, where: str) -> Any:
    """``v`` checked against a field annotation (int, float, bool, str, tuples, Optional);
    integral floats become ints for int fields. Other annotations are left to the class."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if v is None and type(None) in args:
            return v
        inner = [a for a in args if a is not type(None)]
        return _check_value(v, inner[0], where) if len(inner) == 1 else v
    if origin is tuple:
        if not isinstance(v, (list, tuple)):
            raise ConfigError(f"{where} must be a list, got {show_value(v)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_check_value(x, args[0], f"{where}[{i}]") for i, x in enumerate(v))
        if args and len(args) != len(v):
            raise ConfigError(f"{where} must be a list of {len(args)} values, got {show_value(v)}")
        return tuple(_check_value(x, a, f"{where}[{i}]") for i, (x, a) in enumerate(zip(v, args))) if args else v
    if hint is bool:
        ok = isinstance(v, bool)
    elif hint is int:
        ok = isinstance(v, int) and not isinstance(v, bool)
        if isinstance(v, float) and math.isfinite(v) and v.is_integer():
            v, ok = int(v), True
    elif hint is float:
        if isinstance(v, str):  # YAML 1.1 reads 1e-3 (no dot) as text; a number is meant
            try:
                v = float(v)
            except ValueError:
                pass
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    elif hint is str:
        ok = isinstance(v, str)
    else:
        return v
    if not ok:
        raise ConfigError(f"{where} must be {_kind(hint)}, got {show_value(v)}")
    return v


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
    unknown = sorted(str(k)[:40] for k in set(raw) - names)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; "
                          f"allowed: {', '.join(sorted(names))}")
    try:
        hints = typing.get_type_hints(cls)
    except Exception:  # an annotation that does not resolve: leave the checks to the class
        hints = {}
    sections = sections or {}
    kwargs = {}
    for k, v in raw.items():
        if k in sections:
            sub, inner = sections[k] if isinstance(sections[k], tuple) else (sections[k], None)
            v = build_dataclass(sub, v, f"{where}.{k}", inner, tuples=tuples, none_is_empty=none_is_empty)
        else:
            if k in hints:
                checked = _check_value(v, hints[k], f"{where}.{k}")
                v = checked if tuples or not isinstance(v, list) else v
            if tuples and isinstance(v, list):
                v = tuple(v)
        kwargs[k] = v
    try:
        return cls(**kwargs)
    except RapnetError:
        raise
    except (TypeError, ValueError, ArithmeticError) as exc:
        raise ConfigError(f"{where}: {exc}") from exc


@contextlib.contextmanager
def config_errors(where: str):
    """Turn what reading a hand-written config mapping may raise into a ConfigError naming
    ``where``: a missing key, a value of the wrong type or range (ConfigErrors pass as they are)."""
    try:
        yield
    except ConfigError:
        raise
    except KeyError as exc:
        raise ConfigError(f"{where}: missing key {exc.args[0]}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None
