"""YAML mapping files: safe loading, and errors of the caller's type that say what was expected."""

from __future__ import annotations

import pytest

from rapnet.errors import ConfigError, FormatError
from rapnet.io.yamlfile import read_yaml_mapping


def test_reads_a_mapping_and_never_executes(tmp_path):
    p = tmp_path / "a.yaml"
    p.write_text("a: 1\nb: [1, 2]\n")
    assert read_yaml_mapping(p, ConfigError) == {"a": 1, "b": [1, 2]}
    p.write_text("!!python/object/apply:os.system ['echo no']\n")
    with pytest.raises(FormatError, match="not valid YAML"):
        read_yaml_mapping(p, FormatError)


def test_empty_and_non_mappings(tmp_path):
    p = tmp_path / "a.yaml"
    p.write_text("")
    assert read_yaml_mapping(p, ConfigError, empty_ok=True) == {}
    with pytest.raises(ConfigError, match="expected a preset at the top level, got NoneType"):
        read_yaml_mapping(p, ConfigError, "a preset")
    p.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="got list"):
        read_yaml_mapping(p, ConfigError, empty_ok=True)
