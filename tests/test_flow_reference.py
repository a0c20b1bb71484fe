"""The finite-element reference of the DFG 2D-1 benchmark (structure.flow_reference), and the
SPH runs' pressure and viscous parts of cD judged against its split."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from tests.conftest import REUSE_RUNS_ENV

#: Schäfer & Turek (1996), case 2D-1, the bounds their benchmark set (../shared/references:
#: cD and cL); the pressure difference across the cylinder, p(0.15, 0.2) - p(0.25, 0.2), is
#: from the same table (0.1172-0.1176), not in ../shared/references
DFG_CD_BAND = (5.57, 5.59)
DFG_CL_BAND = (0.0104, 0.0110)
DFG_DELTA_P_BAND = (0.1172, 0.1176)


def test_dfg_channel_mesh_has_the_named_groups(tmp_path):
    import gmsh

    from meshes.channel import dfg_channel_msh

    path = dfg_channel_msh(tmp_path / "dfg.msh", body_size=0.01, far_size=0.04)
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(str(path))
        names = {gmsh.model.getPhysicalName(d, t): d for d, t in gmsh.model.getPhysicalGroups()}
        circle = gmsh.model.getEntitiesForPhysicalGroup(1, [t for d, t in
                                                           gmsh.model.getPhysicalGroups()
                                                           if gmsh.model.getPhysicalName(d, t)
                                                           == "cylinder"][0])
        x0, y0, _, x1, y1, _ = gmsh.model.getBoundingBox(1, int(circle[0]))
    finally:
        gmsh.finalize()
    assert names == {"inflow": 1, "outflow": 1, "walls": 1, "cylinder": 1, "volume": 2}
    assert (x0, y0, x1, y1) == pytest.approx((0.15, 0.15, 0.25, 0.25), abs=1e-6)


def test_dfg_channel_mesh_rejects_a_cylinder_outside_the_channel(tmp_path):
    from meshes.channel import dfg_channel_msh

    with pytest.raises(ValueError, match="must lie inside"):
        dfg_channel_msh(tmp_path / "x.msh", body_size=0.01, far_size=0.04, center=(0.2, 0.39))
    with pytest.raises(ValueError, match="body_size"):
        dfg_channel_msh(tmp_path / "x.msh", body_size=0.05, far_size=0.01)


def test_fem_reference_reproduces_the_dfg_benchmark(tmp_path):
    """At D/40 on the cylinder (57,161 dofs; measured cD 5.579525, cL 0.010619, Δp 0.117521
    against the benchmark's converged 5.5795, 0.01062, 0.11752): all three inside the
    published bounds, and the surface integral's cD within 0.1 % of the volume form's."""
    from meshes.channel import dfg_channel_msh
    from structure.flow_reference import solve_dfg_channel

    msh = dfg_channel_msh(tmp_path / "dfg.msh", body_size=0.0025, far_size=0.02)
    probes = np.array([[0.15, 0.2], [0.25, 0.2]])
    r = solve_dfg_channel(msh, pressure_probes=probes)
    assert DFG_CD_BAND[0] <= r.cd <= DFG_CD_BAND[1], r
    assert DFG_CL_BAND[0] <= r.cl <= DFG_CL_BAND[1], r
    assert DFG_DELTA_P_BAND[0] <= r.delta_p <= DFG_DELTA_P_BAND[1], r
    assert r.cd_surface == pytest.approx(r.cd, rel=1e-3)
    assert r.cd_pressure + r.cd_viscous == pytest.approx(r.cd_surface, rel=1e-12)
    assert r.probe_pressure[0] - r.probe_pressure[1] == pytest.approx(r.delta_p, rel=1e-12)
    assert r.newton_iterations <= 10


def test_fem_reference_refuses_a_probe_outside_the_fluid(tmp_path):
    from meshes.channel import dfg_channel_msh
    from structure.flow_reference import solve_dfg_channel

    msh = dfg_channel_msh(tmp_path / "dfg.msh", body_size=0.01, far_size=0.04)
    with pytest.raises(ValueError, match="outside the fluid mesh"):
        solve_dfg_channel(msh, pressure_probes=np.array([[0.2, 0.2]]))


def fem_reference() -> dict:
    """The recorded reference (docs/runs/dfg-2d-1-fem) where runs are reused, else a fresh
    one written there (about two minutes)."""
    from coupling.fem_reference import DEFAULT_OUT, dfg_reference

    path = DEFAULT_OUT / "summary.json"
    if os.environ.get(REUSE_RUNS_ENV, "0") in ("1", "only") and path.exists():
        return json.loads(path.read_text())
    return dfg_reference(DEFAULT_OUT)


@pytest.mark.validate
def test_fem_reference_split_converges_with_the_mesh():
    """D/20 to D/160 on the cylinder (coupling.fem_reference.MESH_LEVELS). Measured: cD
    5.579431, 5.579525, 5.579533, 5.579535; the pressure part 3.6256, 3.6302, 3.6313, 3.6315
    and the viscous part 1.9460, 1.9475, 1.9478, 1.9479. Targets: the finest cD, cL and Δp
    inside the published bounds, and the last refinement moving each part by under 1e-3 of
    its value, so that the split is a reference to judge the SPH's parts against."""
    reference = fem_reference()
    fine, medium = reference["rows"][-1], reference["rows"][-2]
    assert DFG_CD_BAND[0] <= fine["cd"] <= DFG_CD_BAND[1]
    assert DFG_CL_BAND[0] <= fine["cl"] <= DFG_CL_BAND[1]
    assert DFG_DELTA_P_BAND[0] <= fine["delta_p"] <= DFG_DELTA_P_BAND[1]
    for part in ("cd_pressure", "cd_viscous"):
        assert abs(fine[part] - medium[part]) < 1e-3 * abs(fine[part]), part
