"""The finite-element reference of the DFG 2D-1 benchmark (structure.flow_reference), and the
SPH runs' pressure and viscous parts of cD judged against its split."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import recorded_reference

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
    # the stagnation points are on the no-slip wall
    np.testing.assert_allclose(r.probe_velocity, 0.0, atol=1e-12)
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

    return recorded_reference(DEFAULT_OUT, dfg_reference)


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


# ------------------------------------------------------- the SPH operator on the exact pressure
#: The resolutions of the static pressure checks, and the case's sound speed (c0 = 10 U_max)
#: against one so high that the density stays at ρ0 (the incompressible limit)
STATIC_RESOLUTIONS = (20, 40, 80)
CASE_C0, INCOMPRESSIBLE_C0 = 3.0, 300.0


@pytest.fixture(scope="module")
def exact_pressure(tmp_path_factory):
    """The reference (D/40 on the cylinder: pressure part 3.6302) at the fluid ring points of
    tests.test_no_slip.fitted_ring_simulation for each of STATIC_RESOLUTIONS, and on the wall
    at 1° steps from the rear stagnation point: (forces, {per_d: kinematic pressures}, wall)."""
    from meshes.channel import dfg_channel_msh
    from structure.flow_reference import solve_dfg_channel
    from tests.test_no_slip import fitted_ring_simulation

    points = {}
    for per_d in STATIC_RESOLUTIONS:
        sim, n_f = fitted_ring_simulation(per_d)
        points[per_d] = sim.particles.position[:n_f, :2].copy()
    angle = np.radians(np.arange(360.0))
    wall = np.array([0.2, 0.2]) + 0.05 * np.column_stack([np.cos(angle), np.sin(angle)])
    msh = dfg_channel_msh(tmp_path_factory.mktemp("fem") / "dfg.msh", body_size=0.0025,
                          far_size=0.02)
    forces = solve_dfg_channel(msh, pressure_probes=np.concatenate([*points.values(), wall]))
    values, start = {}, 0
    for per_d, xy in points.items():
        values[per_d] = np.array(forces.probe_pressure[start:start + len(xy)])
        start += len(xy)
    return forces, values, np.array(forces.probe_pressure[start:])


def static_pressure_part(per_d: int, c0: float, kinematic: np.ndarray,
                         constant_volume: bool = False) -> float:
    """The pressure part of cD that the pair loop gives the cylinder of
    tests.test_no_slip.fitted_ring_simulation when its fluid carries the reference's pressure
    (ρ0 = 1000, no background): each fluid particle's density from the Tait EOS at that
    pressure and its mass ρ dp², so that its volume stays the lattice's dp², as a compressed
    fluid's particles would draw together to keep; the body's pressure and density are
    Adami's extrapolation, with the fixed mass ρ0 dp² the runs give every particle (or, with
    ``constant_volume``, the mass ρ_w dp² of walls.constant_volume)."""
    from fluid.equations import tait_density
    from fluid.forces import BodyForces
    from tests.test_no_slip import fitted_ring_simulation

    sim, n_f = fitted_ring_simulation(per_d, c0=c0, constant_wall_volume=constant_volume)
    p, s, dp = sim.particles, sim.scheme, 0.1 / per_d
    for i in range(n_f):
        p.density[i] = tait_density(1000.0 * kinematic[i], s.rho0, s.b_coeff, s.gamma)
    p.mass[:n_f] = p.density[:n_f] * dp * dp
    sim.start()
    _, pressure, _ = BodyForces(sim, [(0.2, 0.2)]).particle_forces(0)
    return 2.0 * float(pressure[:, 0].sum()) / (1000.0 * 0.2**2 * 0.1)


def test_static_pressure_part_loses_the_wall_particles_compression(exact_pressure):
    """The body's particles keep their spacing but the pair loop gives them the volume
    m/ρ_w, with ρ_w the Tait density of their extrapolated pressure P_w: so the pressure
    force on them carries ρ0/ρ_w = (1 + P_w/B)^(-1/γ), about 1 - P_w/(ρ0 c0²). Over the
    reference's wall pressure that factor takes -1.19 % off the pressure part at the case's
    c0 = 10 U_max = 3 m/s (computed here); measured as the ratio of the static pressure part
    at c0 = 3 and 300 m/s: -1.13, -1.16, -1.18 % at D/20, D/40, D/80 (the static part
    itself -4.96, -2.95, -2.35 % at c0 = 3, against -8.7, -5.7 and -4.6 % in the runs at
    D/10, D/20 and D/40, whose particles are not on rings). Target: within 0.15
    percentage points of the factor at each, so that the factor, not the kernel, is the
    cause. This holds the fluid still; in a run it rearranges, and walls.constant_volume,
    which removes the factor here (the test below), moves the DFG runs' pressure part by
    -0.33 % and -0.09 % at D/10 and D/20 (tests/test_validation_flow.py)."""
    forces, values, wall = exact_pressure
    angle = np.radians(np.arange(360.0))
    b = 1000.0 * CASE_C0**2 / 7.0
    pressure = 1000.0 * wall
    factor = np.sum(pressure * (1 + pressure / b) ** (-1 / 7) * np.cos(angle)) / np.sum(
        pressure * np.cos(angle)) - 1.0
    assert factor == pytest.approx(-0.0119, abs=5e-4)
    for per_d in STATIC_RESOLUTIONS:
        ratio = (static_pressure_part(per_d, CASE_C0, values[per_d])
                 / static_pressure_part(per_d, INCOMPRESSIBLE_C0, values[per_d]) - 1.0)
        assert ratio == pytest.approx(factor, abs=1.5e-3), per_d


def test_static_pressure_part_converges_in_the_incompressible_limit(exact_pressure):
    """In the incompressible limit (c0 = 300 m/s) the static pressure part on fitted rings
    approaches the reference's from below: measured -3.88, -1.81, -1.19 % at D/20, D/40,
    D/80 (the steps shrink to 0.30 of the last; Richardson's limit about -0.9 %, so a part of
    the operator's error, Adami's Shepard-mean wall pressure with no term for the flow's own
    pressure gradient, stays at h = 2 dp). Target: each error below the last, and within the
    issue's 3 % at D/40."""
    forces, values, _ = exact_pressure
    errors = [static_pressure_part(per_d, INCOMPRESSIBLE_C0, values[per_d])
              / forces.cd_pressure - 1.0 for per_d in STATIC_RESOLUTIONS]
    assert all(abs(fine) < abs(coarse) for coarse, fine in zip(errors[:-1], errors[1:],
                                                                strict=True)), errors
    assert abs(errors[1]) < 0.03, errors


def test_constant_wall_volume_restores_the_incompressible_pressure_part(exact_pressure):
    """walls.constant_volume gives each body particle the mass ρ_w dp², so that its volume
    stays dp² under pressure: the static pressure part at the case's c0 then matches the
    incompressible limit's (c0 = 300 m/s, fixed mass) to within 0.15 % at each D/dp, where
    with the fixed mass it is 1.13-1.18 % below (the test above), and the body particles'
    masses are their extrapolated densities times dp², the fluid's untouched."""
    from tests.test_no_slip import fitted_ring_simulation

    forces, values, _ = exact_pressure
    for per_d in STATIC_RESOLUTIONS:
        constant = static_pressure_part(per_d, CASE_C0, values[per_d], constant_volume=True)
        limit = static_pressure_part(per_d, INCOMPRESSIBLE_C0, values[per_d])
        assert constant / limit - 1.0 == pytest.approx(0.0, abs=1.5e-3), per_d
    sim, n_f = fitted_ring_simulation(20, c0=CASE_C0, constant_wall_volume=True)
    sim.particles.density[:n_f] = 1010.0
    sim.start()
    p, dp = sim.particles, 0.1 / 20
    np.testing.assert_allclose(p.mass[n_f:], p.density[n_f:] * dp * dp, rtol=1e-14)
    assert p.density[n_f:].max() > 1000.0  # the pressed layers (the deepest see no fluid)
    np.testing.assert_array_equal(p.mass[:n_f], 1000.0 * dp * dp)
