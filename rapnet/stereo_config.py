"""Frozen, validated configuration of a :class:`rapnet.stereo.StereoMatcher`.

YAML layout of a preset (every key optional except ``cost``)::

    name: census-sgm
    description: census 5x5 + 8-path SGM, dense
    ndisp: 64              # default disparity count when compute() gets no d_max
    color: false           # match colour (true) or grey (false) images
    cost: {name: census, window: 5}
    optimise: {name: sgm, p1: 8, p2: 32, paths: 8}
    refine:
      - {name: subpixel, method: parabola}
      - {name: lr_check, max_diff: 1}
      - {name: median, size: 3}
      - {name: fill_holes, method: background}
      - {name: border_fill, tolerance: 1}   # left band the right view cannot see
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

from rapnet.cost import cost_parameters, list_costs
from rapnet.cost.window import parse_window
from rapnet.config_build import build_dataclass, show_value
from rapnet.errors import ConfigError, RapnetError
from rapnet.optim.graphcut import SMOOTHNESS
from rapnet.optim.refine import SUBPIXEL_METHODS

__all__ = ["CostConfig", "WTAConfig", "SGMConfig", "GraphCutConfig", "StepConfig", "StereoConfig", "VOLUME_STEPS"]

VOLUME_STEPS = ("subpixel", "lr_check", "uniqueness")  # read the cost volume at the WTA winners
MAP_STEPS = ("median", "fill_holes", "border_fill")  # rewrite the map; the volume no longer describes it


def _num(v: Any, name: str, lo: float | None = None, hi: float | None = None, integer: bool = False) -> Any:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if ok and integer:
        ok = float(v).is_integer()
    if not ok or (lo is not None and v < lo) or (hi is not None and v > hi):
        kind = "an integer" if integer else "a number"
        bounds = f" in [{lo}, {hi}]" if hi is not None else (f" >= {lo}" if lo is not None else "")
        raise ConfigError(f"{name} must be {kind}{bounds}, got {show_value(v)}")
    return int(v) if integer else float(v)


def _choice(v: Any, name: str, options) -> str:
    if not isinstance(v, (str, int)) or isinstance(v, bool) or v not in options:
        raise ConfigError(f"{name} must be one of {', '.join(map(str, options))}, got {show_value(v)}")
    return v


@dataclass(frozen=True)
class CostConfig:
    """A registered cost and its keyword parameters (checked against its signature)."""

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or self.name not in list_costs():
            raise ConfigError(f"unknown cost {show_value(self.name)}; known costs: {', '.join(list_costs())}")
        params = dict(self.params)
        allowed = cost_parameters(self.name)
        unknown = sorted(str(k)[:40] for k in set(params) - set(allowed))
        if unknown:
            raise ConfigError(
                f"cost {self.name!r}: unknown parameter(s) {', '.join(unknown)}; allowed: {', '.join(allowed) or 'none'}"
            )
        for key in ("window", "aggregate"):
            if key in params:
                if isinstance(params[key], list):
                    params[key] = tuple(params[key])
                try:
                    parse_window(params[key], f"cost {self.name!r} {key}")
                except RapnetError as exc:
                    raise ConfigError(str(exc)) from None
        object.__setattr__(self, "params", MappingProxyType(params))

    @classmethod
    def from_dict(cls, raw: Any) -> "CostConfig":
        if not isinstance(raw, dict) or "name" not in raw:
            raise ConfigError(f"cost: expected a mapping with a 'name' (one of {', '.join(list_costs())}), "
                              f"got {show_value(raw)}")
        raw = dict(raw)
        return cls(raw.pop("name"), raw)


@dataclass(frozen=True)
class WTAConfig:
    """Winner-take-all on the raw volume."""

    name: str = "wta"


@dataclass(frozen=True)
class SGMConfig:
    """Semi-global aggregation then WTA (see :func:`rapnet.optim.sgm`).

    ``paths``: 8, 4, or 3 (horizontal both ways and vertical from the top, one sweep;
    only on the fused census path: census cost without aggregation, numba backend, no
    uniqueness step, checked by :class:`StereoConfig`).
    ``threads`` (1 or 2) is for the fused census path: 2 runs its two sweeps side by
    side, 1 one after the other (same result; on a machine whose cores are busy with
    other work one thread avoids waiting for the other at the meeting point).
    """

    name: str = "sgm"
    p1: float = 8.0
    p2: float = 32.0
    paths: int = 8
    p2_gamma: float = 0.0
    backend: str = "numba"
    threads: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "p1", _num(self.p1, "sgm p1", 0))
        object.__setattr__(self, "p2", _num(self.p2, "sgm p2", 0))
        if self.p2 < self.p1:
            raise ConfigError(f"sgm needs p2 >= p1, got p1={self.p1}, p2={self.p2}")
        object.__setattr__(self, "paths", _num(self.paths, "sgm paths", 3, 8, integer=True))
        _choice(self.paths, "sgm paths", (3, 4, 8))
        object.__setattr__(self, "p2_gamma", _num(self.p2_gamma, "sgm p2_gamma", 0))
        _choice(self.backend, "sgm backend", ("numba", "libsgm"))
        object.__setattr__(self, "threads", _num(self.threads, "sgm threads", 1, 2, integer=True))
        if self.backend == "libsgm" and (self.paths != 8 or self.p2_gamma > 0):
            raise ConfigError("sgm backend 'libsgm' supports paths: 8 with p2_gamma: 0 only")


@dataclass(frozen=True)
class GraphCutConfig:
    """Alpha-expansion graph cuts (small crops; see :func:`rapnet.optim.graphcut`)."""

    name: str = "graphcut"
    lam: float = 20.0
    smoothness: str = "l1"
    tau: float | None = None
    cycles: int = 3

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", _num(self.lam, "graphcut lam", 0))
        _choice(self.smoothness, "graphcut smoothness", SMOOTHNESS)
        if self.tau is not None:
            object.__setattr__(self, "tau", _num(self.tau, "graphcut tau", 1e-9))
        object.__setattr__(self, "cycles", _num(self.cycles, "graphcut cycles", 1, 100, integer=True))


_OPTIMISERS = {"wta": WTAConfig, "sgm": SGMConfig, "graphcut": GraphCutConfig}

_STEP_PARAMS: dict[str, dict[str, Any]] = {
    "subpixel": {"method": "parabola"},
    "lr_check": {"max_diff": 1.0, "roi_margin": True},  # roi_margin: see rapnet.roi.chain_margin
    "uniqueness": {"ratio": 0.1},
    "median": {"size": 3},
    "fill_holes": {"method": "background"},
    "border_fill": {"tolerance": 1.0},
}


@dataclass(frozen=True)
class StepConfig:
    """One refinement step: a name and its parameters (attributes by name, e.g. ``step.size``)."""

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or self.name not in _STEP_PARAMS:
            raise ConfigError(f"unknown refinement step {show_value(self.name)}; known: {', '.join(_STEP_PARAMS)}")
        defaults = _STEP_PARAMS[self.name]
        unknown = sorted(str(k)[:40] for k in set(self.params) - set(defaults))
        if unknown:
            raise ConfigError(f"refine step {self.name!r}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(defaults)}")
        p = {**defaults, **self.params}
        n = self.name
        if n == "subpixel":
            _choice(p["method"], "subpixel method", SUBPIXEL_METHODS)
        elif n == "lr_check":
            p["max_diff"] = _num(p["max_diff"], "lr_check max_diff", 0)
            if not isinstance(p["roi_margin"], bool):
                raise ConfigError(f"lr_check roi_margin must be true or false, got {show_value(p['roi_margin'])}")
        elif n == "uniqueness":
            p["ratio"] = _num(p["ratio"], "uniqueness ratio", 0, 0.99)
        elif n == "median":
            p["size"] = _choice(p["size"], "median size", (1, 3, 5))
        elif n == "fill_holes":
            _choice(p["method"], "fill_holes method", ("background", "nearest"))
        elif n == "border_fill":
            p["tolerance"] = _num(p["tolerance"], "border_fill tolerance", 0)
        object.__setattr__(self, "params", MappingProxyType(p))

    def __getattr__(self, key: str) -> Any:
        params = self.__dict__.get("params", {})
        if key in params:
            return params[key]
        raise AttributeError(key)

    @classmethod
    def from_dict(cls, raw: Any) -> "StepConfig":
        if isinstance(raw, str):
            raw = {"name": raw}
        if not isinstance(raw, dict) or "name" not in raw:
            raise ConfigError(f"refine: each step is a name or a mapping with 'name', got {show_value(raw)}")
        raw = dict(raw)
        return cls(raw.pop("name"), raw)


@dataclass(frozen=True)
class StereoConfig:
    """The whole chain. Build from a mapping with :meth:`from_dict` (checks keys and order)."""

    cost: CostConfig
    optimise: WTAConfig | SGMConfig | GraphCutConfig = field(default_factory=WTAConfig)
    refine: tuple[StepConfig, ...] = ()
    ndisp: int = 64
    color: bool = False
    name: str = "custom"
    description: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "ndisp", _num(self.ndisp, "ndisp", 1, integer=True))
        if not isinstance(self.color, bool):
            raise ConfigError(f"color must be true or false, got {show_value(self.color)}")
        for key in ("name", "description"):
            if not isinstance(getattr(self, key), str):
                raise ConfigError(f"{key} must be text, got {show_value(getattr(self, key))}")
        object.__setattr__(self, "refine", tuple(self.refine))
        self._check_order()

    def _check_three_paths(self) -> None:
        opt = self.optimise
        if not (isinstance(opt, SGMConfig) and opt.paths == 3):
            return
        ok = (self.cost.name == "census" and parse_window(self.cost.params.get("aggregate", 1)) == (1, 1)
              and opt.backend == "numba" and all(s.name != "uniqueness" for s in self.refine))
        if not ok:
            raise ConfigError(
                "sgm paths: 3 exists only on the fused census path (cost census without aggregate, "
                "backend numba, no uniqueness step); use paths 4 or 8 with this chain"
            )

    def _check_order(self) -> None:
        self._check_three_paths()
        names = [s.name for s in self.refine]
        for n in set(names):
            if names.count(n) > 1:
                raise ConfigError(f"refine step {n!r} appears {names.count(n)} times; use it once")
        for i, n in enumerate(names):
            if n not in VOLUME_STEPS:
                continue
            if self.optimise.name == "graphcut":
                raise ConfigError(
                    f"refine step {n!r} reads the cost volume at WTA winners, but graphcut leaves "
                    f"no winners behind; use it with wta or sgm, or drop it"
                )
            earlier = [m for m in names[:i] if m in MAP_STEPS]
            if earlier:
                raise ConfigError(
                    f"refine step {n!r} reads the cost volume, so it must come before {earlier[0]!r}, "
                    f"which rewrites the map (order given: {', '.join(names)})"
                )

    @classmethod
    def from_dict(cls, raw: Any) -> "StereoConfig":
        if not isinstance(raw, dict):
            raise ConfigError(f"stereo config: expected a mapping, got {type(raw).__name__}")
        raw = dict(raw)
        allowed = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(str(k)[:40] for k in set(raw) - allowed)
        if unknown:
            raise ConfigError(f"stereo config: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}")
        if "cost" not in raw:
            raise ConfigError("stereo config: 'cost' is required (e.g. {name: census, window: 5})")
        raw["cost"] = CostConfig.from_dict(raw["cost"])
        opt = raw.get("optimise", {"name": "wta"})
        if isinstance(opt, str):
            opt = {"name": opt}
        if not isinstance(opt, dict) or not isinstance(opt.get("name"), str) or opt["name"] not in _OPTIMISERS:
            got = opt.get("name") if isinstance(opt, dict) else opt
            raise ConfigError(f"optimise: name must be one of {', '.join(_OPTIMISERS)}, got {show_value(got)}")
        raw["optimise"] = build_dataclass(_OPTIMISERS[opt["name"]], opt, f"optimise ({opt['name']})", tuples=False)
        steps = raw.get("refine") or []
        if not isinstance(steps, (list, tuple)):
            raise ConfigError(f"refine: expected a list of steps, got {type(steps).__name__}")
        raw["refine"] = tuple(StepConfig.from_dict(s) for s in steps)
        return cls(**raw)

    def describe(self) -> str:
        """One line: cost(params) -> optimiser -> steps."""
        params = ", ".join(f"{k}={v}" for k, v in self.cost.params.items())
        steps = " -> ".join(s.name for s in self.refine)
        return f"{self.cost.name}({params}) -> {self.optimise.name}" + (f" -> {steps}" if steps else "")
