"""Name -> implementation registry of matching costs, and the checks every cost shares.

A cost is a function ``fn(left, right, d_min, d_max, **params) -> CostVolume`` over the
integer disparities ``[d_min, d_max)``. Classical costs register themselves when
:mod:`rapnet.cost` is imported; others (the learned cost of :mod:`rapnet.nets`) call
:func:`register_cost` with their own name, or are registered by the place of their
function (``"module:function"``), imported on first use:

>>> import numpy as np
>>> from rapnet.cost import register_cost, compute_cost, list_costs
>>> "census" in list_costs()
True
>>> img = np.zeros((4, 6), np.uint8)
>>> compute_cost("sad", img, img, 0, 3, window=1).shape
(4, 6, 3)
"""

from __future__ import annotations

import importlib
import inspect
from typing import Callable, Protocol

import numpy as np

from rapnet.errors import ConfigError, ShapeError, ValueRangeError
from rapnet.types import CostVolume, check_pair_images

__all__ = [
    "CostFunction",
    "register_cost",
    "get_cost",
    "list_costs",
    "compute_cost",
    "call_cost",
    "check_disparity_range",
    "cost_parameters",
]


class CostFunction(Protocol):
    def __call__(self, left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, **params) -> CostVolume:
        ...


_REGISTRY: dict[str, Callable[..., CostVolume] | str] = {}


def register_cost(name: str, fn: Callable[..., CostVolume] | str, *, overwrite: bool = False) -> None:
    """Make ``fn`` available under ``name`` (for :func:`compute_cost` and the presets).

    Args:
        name: lower-case identifier used in configs (e.g. ``"luo"``).
        fn: ``fn(left, right, d_min, d_max, **params) -> CostVolume``; its keyword
            parameters (with defaults) are the keys a preset may set. Or its place as
            ``"package.module:function"``: the module is imported when the cost is first
            looked up (:func:`get_cost`), so registering it imports nothing.
        overwrite: replace an existing entry instead of raising.

    Raises:
        ConfigError: the name is taken (and ``overwrite`` is False) or not an identifier,
        or ``fn`` is neither callable nor a ``module:function`` string.
    """
    if not isinstance(name, str) or not name or name != name.strip().lower():
        raise ConfigError(f"cost name must be a non-empty lower-case string, got {name!r}")
    if isinstance(fn, str):
        if fn.count(":") != 1 or not all(fn.split(":")):
            raise ConfigError(f"cost {name!r}: a lazy cost is 'package.module:function', got {fn!r}")
    elif not callable(fn):
        raise ConfigError(f"cost {name!r}: expected a callable, got {type(fn).__name__}")
    if name in _REGISTRY and not overwrite and _REGISTRY[name] is not fn and _REGISTRY[name] != fn:
        raise ConfigError(f"cost {name!r} is already registered; pass overwrite=True to replace it")
    _REGISTRY[name] = fn


def list_costs() -> list[str]:
    """Names of the registered costs, sorted (lazy ones included, without importing them)."""
    return sorted(_REGISTRY)


def get_cost(name: str) -> Callable[..., CostVolume]:
    """The cost function registered as ``name``; ConfigError listing the known ones if none.

    A cost registered as ``"module:function"`` is imported here, on its first look-up.
    """
    try:
        fn = _REGISTRY[name]
    except KeyError:
        raise ConfigError(f"unknown cost {name!r}; known costs: {', '.join(list_costs())}") from None
    if isinstance(fn, str):
        module, attr = fn.split(":")
        try:
            fn = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"cost {name!r}: cannot load {_REGISTRY[name]!r} ({exc})") from exc
        _REGISTRY[name] = fn
    return fn


def cost_parameters(name: str) -> dict[str, object]:
    """Keyword parameters (name -> default) a cost accepts beyond the images and range."""
    sig = inspect.signature(get_cost(name))
    out: dict[str, object] = {}
    for i, p in enumerate(sig.parameters.values()):
        if i < 4 or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        out[p.name] = None if p.default is inspect.Parameter.empty else p.default
    return out


def check_disparity_range(width: int, d_min: int, d_max: int) -> tuple[int, int]:
    """Check that integer disparities ``[d_min, d_max)`` can be searched in an image of ``width``.

    Returns ``(d_min, d_max)`` as ints. Raises :class:`ValueRangeError` otherwise.
    """
    for name, v in (("d_min", d_min), ("d_max", d_max)):
        if isinstance(v, bool) or not float(v).is_integer():
            raise ValueRangeError(f"{name} must be an integer number of pixels, got {v!r}")
    d_min, d_max = int(d_min), int(d_max)
    if d_max <= d_min:
        raise ValueRangeError(f"disparity range is empty: need d_min < d_max, got [{d_min}, {d_max})")
    if d_max - 1 >= width or d_min <= -width:
        raise ValueRangeError(
            f"disparity range [{d_min}, {d_max}) does not fit an image {width} pixels wide: "
            f"every disparity must satisfy -{width} < d < {width}"
        )
    return d_min, d_max


def compute_cost(name: str, left: np.ndarray, right: np.ndarray, d_min: int, d_max: int, **params) -> CostVolume:
    """Check the inputs, run the cost ``name``, and check what it returned.

    Args:
        name: a registered cost (see :func:`list_costs`).
        left, right: images (H, W) or (H, W, C), uint8/uint16/float, same shape.
        d_min, d_max: integer disparity range ``[d_min, d_max)``.
        **params: the cost's own parameters (window, ...); unknown ones raise ConfigError.

    Returns:
        CostVolume of shape (H, W, d_max - d_min), lower is better, +inf where x - d
        leaves the right image.
    """
    return _run(name, left, right, d_min, d_max, params, check_images=True)


def call_cost(name: str, left: np.ndarray, right: np.ndarray, d_min: int, d_max: int,
              params: dict | None = None) -> CostVolume:
    """:func:`compute_cost` for images the caller has already checked (:func:`rapnet.types.check_pair_images`).

    Checks the parameters, the range and the result as :func:`compute_cost` does, without
    a second pass over the images (:meth:`rapnet.stereo.StereoMatcher.compute` checks
    them once, before converting them).
    """
    return _run(name, left, right, d_min, d_max, dict(params or {}), check_images=False)


def _run(name: str, left, right, d_min, d_max, params: dict, check_images: bool) -> CostVolume:
    fn = get_cost(name)
    known = cost_parameters(name)
    has_var_kw = any(p.kind == p.VAR_KEYWORD for p in inspect.signature(fn).parameters.values())
    unknown = sorted(set(params) - set(known))
    if unknown and not has_var_kw:
        raise ConfigError(
            f"cost {name!r} has no parameter(s) {', '.join(unknown)}; it accepts: {', '.join(known) or 'none'}"
        )
    if check_images:
        check_pair_images(left, right)
    d_min, d_max = check_disparity_range(left.shape[1], d_min, d_max)
    cv = fn(left, right, d_min, d_max, **params)
    expected = (left.shape[0], left.shape[1], d_max - d_min)
    if not isinstance(cv, CostVolume) or cv.shape != expected or cv.d_min != d_min:
        got = getattr(cv, "shape", type(cv).__name__)
        raise ShapeError(f"cost {name!r} returned {got}; expected a CostVolume {expected} with d_min={d_min}")
    return cv
