"""case.toml validation: every bad input names the key, the value and what is allowed."""

from __future__ import annotations

from pathlib import Path

import pytest

from coupling.config import load_case
from coupling.schema import ConfigError

from .conftest import CASES, sphfsi


def _case(tmp_path: Path, text: str) -> Path:
    (tmp_path / "case.toml").write_text(text)
    return tmp_path


def test_every_shipped_case_is_valid():
    for case_toml in sorted(CASES.glob("*/case.toml")):
        load_case(case_toml.parent)


def test_defaults_resolve(tmp_path):
    cfg = load_case(_case(tmp_path, ""))
    assert cfg.dim == 2
    assert cfg.time.integrator == "symplectic"
    assert cfg.smoothing_length == pytest.approx(1.3 * cfg.fluid.dp)
    assert cfg.case.name == tmp_path.name


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("[time]\nendd = 1.0\n", ["'time.endd'", "end", "integrator"]),
        ("[tyme]\nend = 1.0\n", ["[tyme]", "time"]),
        ("[time]\nend = 'soon'\n", ["'time.end'", "'soon'", "number"]),
        ("[time]\nend = -1.0\n", ["'time.end'", "-1.0", "greater than 0"]),
        ("[time]\nintegrator = 'rk4'\n", ["'time.integrator'", "'rk4'", "'beeman'",
                                          "'predictor_corrector'"]),
        ("[fluid]\nkernel = 'gauss'\n", ["'fluid.kernel'", "'gauss'", "'wendland_c2'"]),
        ("[fluid]\ndp = 0.5\n", ["'fluid.dp'", "0.5", "quarter"]),
        ("[geometry]\nwater_size = [2.0, 0.3]\n", ["water block", "outside the tank"]),
        ("[geometry]\nwater_origin = [0.0]\n", ["'geometry.water_origin'", "2 entries"]),
        ("[geometry]\nobstacles = [[0.5, 0.0, 0.4, 0.1]]\n", ["'geometry.obstacles[0]'",
                                                              "lower < upper"]),
        ("[output]\nprobes = [[5.0, 0.1]]\n", ["'output.probes[0]'", "inside the tank"]),
        ("time = 3\n", ["'time' must be a section"]),
        ("[walls]\nlayers = 1.5\n", ["'walls.layers'", "integer"]),
    ],
)
def test_bad_input_is_named(tmp_path, text, fragments):
    with pytest.raises(ConfigError) as info:
        load_case(_case(tmp_path, text))
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, message


def test_set_overrides_are_validated_like_the_file(tmp_path):
    case = _case(tmp_path, "")
    cfg = load_case(case, ["time.end=0.25", "fluid.kernel=wendland_c2",
                           "output.probes=[[0.1,0.1]]"])
    assert cfg.time.end == 0.25
    assert cfg.fluid.kernel == "wendland_c2"
    assert cfg.output.probes == ((0.1, 0.1),)
    with pytest.raises(ConfigError, match="'time.cfl'"):
        load_case(case, ["time.cfl=-3"])
    with pytest.raises(ConfigError, match="'time.bogus'"):
        load_case(case, ["time.bogus=1"])
    with pytest.raises(ConfigError, match="section and a key"):
        load_case(case, ["end=1"])


def test_cli_bad_input_exits_2_without_traceback(tmp_path):
    case = _case(tmp_path, "[time]\nintegrator = 'rk4'\n")
    (tmp_path / "output").mkdir()
    (tmp_path / "output" / "keep.txt").write_text("precious")
    proc = sphfsi("run", str(case), "--force")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "'time.integrator'" in proc.stderr
    # Nothing already written is lost.
    assert (tmp_path / "output" / "keep.txt").read_text() == "precious"
    proc = sphfsi("run", str(case), "--set", "time.integrator=verlet", "--set", "fluid.dp=9")
    assert proc.returncode == 2 and "'fluid.dp'" in proc.stderr


def test_readme_key_reference_is_current():
    """The README's key reference is generated from the schema; regenerate it with
    `python -m coupling.docs` after changing a key."""
    from coupling.docs import key_reference

    from .conftest import REPO

    assert key_reference() in (REPO / "README.md").read_text()


@pytest.mark.parametrize(("sets", "fragments"), [
    (["bodies.cylinder.strip_edges=[1.0]"], ["'bodies.cylinder.strip_edges'", "[1.0]",
                                              "at least two", "increasing"]),
    (["bodies.cylinder.strip_edges=[0.9,1.1,1.0]"], ["'bodies.cylinder.strip_edges'",
                                                     "[0.9, 1.1, 1.0]", "increasing"]),
    (["bodies.cylinder.strip_axis=z", "bodies.cylinder.strip_edges=[0.0,0.1]"],
     ["'bodies.cylinder.strip_axis'", "'z'", "2D", "['x', 'y']"]),
    (["bodies.cylinder.strip_axis=r"], ["'bodies.cylinder.strip_axis'", "'r'", "'x'"]),
])
def test_bad_strips_are_named(sets, fragments):
    with pytest.raises(ConfigError) as info:
        load_case(CASES / "cylinder-re20", sets)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, message


def test_strips_load():
    cfg = load_case(CASES / "cylinder-re20", ["bodies.cylinder.strip_axis=y",
                                              "bodies.cylinder.strip_edges=[0.9,1.0,1.1]"])
    body = dict(cfg.bodies)["cylinder"]
    assert (body.strip_axis, body.strip_edges) == ("y", (0.9, 1.0, 1.1))
