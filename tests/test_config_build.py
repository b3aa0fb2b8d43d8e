"""One builder for config dataclasses: mappings only, unknown keys named, nested sections."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from rapnet.config_build import build_dataclass
from rapnet.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    size: int = 1

    def __post_init__(self) -> None:
        if self.size < 1:
            raise ConfigError(f"size must be >= 1, got {self.size}")


@dataclass(frozen=True)
class Outer:
    name: str = "x"
    sizes: tuple = ()
    inner: Inner = Inner()


def test_builds_nested_sections_and_tuples():
    cfg = build_dataclass(Outer, {"name": "a", "sizes": [1, 2], "inner": {"size": 3}}, "f.yaml", {"inner": Inner})
    assert cfg == Outer("a", (1, 2), Inner(3))
    assert build_dataclass(Outer, {"sizes": [1]}, "f", tuples=False).sizes == [1]
    assert build_dataclass(Outer, None, "f", none_is_empty=True) == Outer()


@pytest.mark.parametrize("raw, match", [
    ([1, 2], r"f.yaml: expected a mapping, got list"),
    ({"nmae": "a", "zz": 1}, r"f.yaml: unknown key\(s\) nmae, zz; allowed: inner, name, sizes"),
    ({"inner": {"sise": 2}}, r"f.yaml.inner: unknown key\(s\) sise; allowed: size"),
    ({"inner": {"size": 0}}, r"size must be >= 1, got 0"),
])
def test_bad_mappings_say_where_and_what(raw, match):
    with pytest.raises(ConfigError, match=match):
        build_dataclass(Outer, raw, "f.yaml", {"inner": Inner})


@dataclass(frozen=True)
class Rate:
    lr: float = 0.1


def test_float_written_without_a_dot_is_a_number():
    import yaml

    raw = yaml.safe_load("lr: 1e-3\n")
    assert raw["lr"] == "1e-3"                     # what YAML 1.1 makes of it
    assert build_dataclass(Rate, raw, "r.yaml").lr == pytest.approx(0.001)
    with pytest.raises(ConfigError, match="lr must be a number"):
        build_dataclass(Rate, {"lr": "fast"}, "r.yaml")
    with pytest.raises(ConfigError, match="lr"):
        build_dataclass(Rate, {"lr": "nan"}, "r.yaml")
