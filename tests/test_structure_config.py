"""[structure] and [structure.load]: defaults, validation messages, the validation cases."""

from __future__ import annotations

import pathlib
import tomllib

import pytest

from coupling.schema import ConfigError, build_section, describe_section
from coupling.structure_config import StructureConfig

CASES = pathlib.Path(__file__).resolve().parents[1] / "cases"


def build(table):
    return build_section(StructureConfig, table, "structure")


def test_defaults_are_valid():
    cfg = build(None)
    assert cfg.model == "elastic" and cfg.element_degree == 2 and cfg.load.type == "uniform_line"
    assert cfg.wetted_length == 0.0
    rows = describe_section(StructureConfig, "structure")
    keys = {row["key"] for row in rows}
    for key in ("structure.E", "structure.nu", "structure.rho", "structure.diameter",
                "structure.length", "structure.wall_thickness", "structure.element_degree",
                "structure.mesh_size", "structure.load.type", "structure.load.direction"):
        assert key in keys
    assert all(row["doc"] for row in rows)


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"wall_thickness": 0.3, "diameter": 0.5}, r"structure\.wall_thickness.*0\.3.*radius"),
        ({"nu": 0.5}, r"structure\.nu.*0\.5"),
        ({"element_degree": 3}, r"structure\.element_degree.*3.*allowed values are 1, 2"),
        ({"mesh_size": 0.0}, r"structure\.mesh_size.*greater than 0"),
        ({"mesh_size": 3.0}, r"structure\.mesh_size.*at most"),
        ({"analysis": "transient"}, r"structure\.analysis.*'transient'"),
        ({"load": {"type": "hydrostatic"}}, r"structure\.still_water_level.*needs water"),
        ({"load": {"type": "wind"}}, r"structure\.load\.type.*'wind'.*'uniform_line'"),
        ({"load": {"type": "file"}}, r"structure\.load\.file"),
        ({"load": {"direction": [0, 0, 0]}}, r"structure\.load\.direction"),
        ({"load": {"force": "big"}}, r"structure\.load\.force.*expected a number"),
        ({"youngs": 1.0}, r"Unknown key 'structure\.youngs'"),
        ({"fixed_groups": ["bottom"]}, r"structure\.fixed_groups.*'bottom'.*base"),
        ({"analysis": "dynamic", "dt": 1.0, "end_time": 0.5}, r"structure\.dt.*end_time"),
    ],
)
def test_rejects_impossible_values(table, message):
    with pytest.raises(ConfigError, match=message):
        build(table)


@pytest.mark.parametrize("case, load", [("cantilever-uniform", "uniform_line"),
                                        ("cantilever-tip", "tip_force")])
def test_validation_cases_load(case, load):
    with open(CASES / case / "case.toml", "rb") as handle:
        document = tomllib.load(handle)
    cfg = build(document["structure"])
    assert cfg.load.type == load and cfg.model == "elastic"
    assert (CASES / case / "README.md").exists()
