"""The dolfinx solver on coarse pier meshes: loads, equilibrium, static, modal and dynamic.

Integration tests in the preCICE "fake participant" spirit: analytic loads on the real
structure, compared with beam theory (``../shared/references/README.md`` section 4).
"""

from __future__ import annotations

import math
import re

import meshio
import numpy as np
import pytest
import ufl
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from meshes import cached_msh
from structure import analytic, loads
from structure.domain import read_domain
from structure.model import ElasticModel, Material

COMM = MPI.COMM_WORLD
E, NU, RHO = 3.0e10, 0.2, 2500.0
D, L = 0.5, 5.0
MATERIAL = Material(E, NU, RHO)
BEAM = analytic.Cantilever(E, NU, L, analytic.CircularSection(D))


@pytest.fixture(scope="module")
def mesh_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("structure_meshes")


def pier(mesh_dir, degree=2, mesh_size=0.125, **params):
    path, _ = cached_msh(mesh_dir, "cylinder", diameter=D, length=L, mesh_size=mesh_size,
                         order=degree, **params)
    return read_domain(path, COMM)


@pytest.fixture(scope="module")
def model(mesh_dir):
    """P2 pier, h = D/4 (2759 cells): the coarse mesh of the fast tests."""
    return ElasticModel(pier(mesh_dir), MATERIAL, 2, axis=(0, 0, 1))


def uniform_line_load(model, q=1e4, direction=(1.0, 0.0, 0.0)):
    facets = model.facet_set("wetted_surface")
    traction = loads.line_load_traction(
        facets.quadrature_points.reshape(-1, 3), lambda s: np.full_like(s, q), direction,
        facets.total_area() / L, model.base_centre, model.axis)
    return model.traction_load("wetted_surface", traction.reshape(facets.num_local, -1, 3))


def tip(model, function=None):
    return model.point_locator(np.array([[0.0, 0.0, L]]))(function or model.u)[0]


@pytest.mark.parametrize("degree", [1, 2])
def test_facet_load_equals_ufl_surface_integral(mesh_dir, degree):
    """Per-facet traction assembly == assemble(inner(t, v) ds), on straight and curved facets."""
    domain = pier(mesh_dir, degree, mesh_size=0.2, still_water_level=3.0)
    model = ElasticModel(domain, MATERIAL, degree)
    facets = model.facet_set("wetted_surface")
    t = np.array([1.0, -2.0, 0.5])
    ours = model.traction_load("wetted_surface", np.tile(t, (facets.num_local, 1)))
    v = ufl.TestFunction(model.V)
    ds = ufl.Measure("ds", domain=domain.mesh, subdomain_data=domain.facet_tags,
                     metadata={"quadrature_degree": 2 * degree + 1})
    form = fem.form(ufl.inner(fem.Constant(domain.mesh, t), v) * ds(domain.tag("wetted_surface")))
    reference = fem.petsc.assemble_vector(form)
    reference.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    difference = ours.getArray() - reference.getArray()
    assert np.abs(difference).max() <= 1e-12 * np.abs(reference.getArray()).max()
    # Geometry: lateral area of the wetted part (flat facets are inscribed, so smaller; curved
    # ones are close), and outward normals (flat facets on a cylinder are tilted).
    exact_area = math.pi * D * 3.0
    if degree == 1:
        assert 0.95 * exact_area < facets.total_area() < exact_area
    else:
        assert facets.total_area() == pytest.approx(exact_area, rel=1e-3)
    radial = facets.centroids[:, :2] / np.linalg.norm(facets.centroids[:, :2], axis=1)[:, None]
    assert np.einsum("ng,ng->n", facets.normals[:, :2], radial).min() > 0.95


def test_per_facet_global_order_round_trip(model):
    facets = model.facet_set("wetted_surface")
    geometry = facets.gather()
    if COMM.rank == 0:
        assert geometry.centroids.shape == (facets.num_global, 3)
        assert np.all(geometry.areas > 0)
    traction = None
    if COMM.rank == 0:
        traction = np.tile([2.0, 0.0, 0.0], (facets.num_global, 1)) * geometry.centroids[:, 2:3]
    global_load = model.traction_load_global("wetted_surface", traction)
    local = np.tile([2.0, 0.0, 0.0], (facets.num_local, 1)) * facets.centroids[:, 2:3]
    local_load = model.traction_load("wetted_surface", local)
    np.testing.assert_allclose(global_load.getArray(), local_load.getArray(), atol=1e-12)
    with pytest.raises(ValueError, match="rows"):
        facets.distribute(np.zeros((3, 3)))


def test_peak_stresses_follow_every_new_displacement(model):
    """The peak stresses are re-read after every solve: zero at rest, then linear in the load
    (a norm PETSc had cached at the first evaluation used to be returned for ever after,
    which reported the one-way dynamic pier's peak stresses as 0 Pa)."""
    model.u.x.array[:] = 0.0
    at_rest = [model.max_abs(f) for f in model.stress_fields()[:2]]
    assert at_rest == [0.0, 0.0]
    peaks = []
    for q in (1e4, 2e4):
        load = uniform_line_load(model, q=q)
        model.solve_static(load)
        peaks.append([model.max_abs(f) for f in model.stress_fields()[:2]])
    assert peaks[0][0] > 0.0 and peaks[0][1] > 0.0
    np.testing.assert_allclose(peaks[1], 2.0 * np.asarray(peaks[0]), rtol=1e-9)


def test_static_uniform_line_load_against_timoshenko(model):
    """Coarse mesh (h = D/4, P2): tip deflection within 1 % of EB + Timoshenko (Cowper)."""
    load = uniform_line_load(model)
    model.solve_static(load)
    measured = tip(model)[0]
    reference = sum(BEAM.tip_deflection_uniform(1e4))
    error = measured / reference - 1.0
    assert abs(error) < 0.01, f"tip {measured:.6e} m vs beam {reference:.6e} m: {error:+.3%}"


def test_p1_locks_in_bending(mesh_dir, model):
    """P1 tetrahedra on the same mesh are far too stiff: why the cases use P2."""
    p1 = ElasticModel(pier(mesh_dir, 1), MATERIAL, 1)
    p1.solve_static(uniform_line_load(p1))
    model.solve_static(uniform_line_load(model))
    reference = sum(BEAM.tip_deflection_uniform(1e4))
    p1_error, p2_error = tip(p1)[0] / reference - 1, tip(model)[0] / reference - 1
    assert p1_error < -0.05 and abs(p2_error) < 0.2 * abs(p1_error)


@pytest.mark.parametrize("kind", ["line", "hydrostatic", "gravity", "nodal", "half_pressure"])
def test_equilibrium_base_reaction_equals_applied_load(model, kind):
    """Sum of the clamped-dof residuals == total applied force and moment (rel < 1e-8)."""
    facets = model.facet_set("wetted_surface")
    points = facets.quadrature_points.reshape(-1, 3)
    normals = facets.quadrature_normals.reshape(-1, 3)
    shape = (facets.num_local, -1, 3)
    if kind == "line":
        load = uniform_line_load(model, 2e4, (0.6, 0.8, 0.0))
    elif kind == "hydrostatic":
        traction = loads.hydrostatic_pressure(points, normals, [0, 1, 0], 1000.0, 9.81, 3.0,
                                              model.base_centre, model.axis)
        load = model.traction_load("wetted_surface", traction.reshape(shape))
    elif kind == "half_pressure":
        traction = loads.half_surface_pressure(points, normals, 5e3, [1, 0, 0])
        load = model.traction_load("wetted_surface", traction.reshape(shape))
    elif kind == "gravity":
        load = model.gravity_load([0.0, 0.0, -9.81])
    else:
        load = model.nodal_load([[0.25, 0.0, 4.0], [0.0, -0.25, 2.0]],
                                [[1e3, 2e3, -5e2], [0.0, 3e3, 1e3]])
    model.solve_static(load)
    force, moment = model.base_reaction(load)
    applied, applied_moment = model.resultant(load)
    assert np.linalg.norm(force - applied) < 1e-8 * np.linalg.norm(applied)
    # Moments relative to the larger of |M| and |F| L (self-weight has almost no moment).
    moment_scale = max(np.linalg.norm(applied_moment), np.linalg.norm(applied) * L)
    assert np.linalg.norm(moment - applied_moment) < 1e-8 * moment_scale
    if kind == "hydrostatic":
        # One-sided hydrostatic head h on a cylinder: F = rho g h^2 D / 2, acting at h/3.
        expected = 1000 * 9.81 * 3.0**2 * D / 2
        assert applied[1] == pytest.approx(expected, rel=2e-3)
        assert -applied_moment[0] / applied[1] == pytest.approx(1.0, rel=5e-3)
    if kind == "gravity":
        volume = math.pi * D**2 / 4 * L
        assert -force[2] == pytest.approx(RHO * 9.81 * volume, rel=1e-3)
    if kind == "nodal":
        np.testing.assert_allclose(applied, [1e3, 5e3, 5e2], rtol=1e-12)


def test_modal_dry_first_bending_frequency(model):
    result = model.modal(4)
    reference = BEAM.frequency(RHO * BEAM.section.area)
    f1, f2 = result.frequencies_hz[:2]
    assert f1 == pytest.approx(f2, rel=1e-3)  # the x and y bending pair
    assert abs(f1 / reference - 1) < 0.02, f"f1 = {f1:.4f} Hz vs {reference:.4f} Hz"
    assert result.modes[0].vector.norm(PETSc.NormType.NORM_INFINITY) == pytest.approx(1.0)


def test_modal_wet_with_added_mass_on_wetted_length(mesh_dir):
    """Added mass rho_w Ca pi D^2/4 on the wetted 4 m of the 5 m pier, against the exact
    two-segment Euler-Bernoulli frequency."""
    level = 4.0
    model = ElasticModel(pier(mesh_dir, still_water_level=level), MATERIAL, 2)
    m_a = analytic.added_mass_per_length(1000.0, 1.0, D)
    model.set_added_mass(m_a * level / model.facet_set("wetted_surface").total_area())
    structural = RHO * BEAM.section.area
    wet = BEAM.frequency_two_mass(structural + m_a, structural, level)
    dry = BEAM.frequency(structural)
    f1 = model.modal(2).frequencies_hz[0]
    assert wet < 0.95 * dry  # the added mass matters here (7 % lower)
    assert abs(f1 / wet - 1) < 0.03, f"wet f1 = {f1:.4f} Hz vs {wet:.4f} Hz"


@pytest.fixture(scope="module")
def dynamic_model(mesh_dir):
    """P2 pier at h = D/2.5 (662 cells) for the time-stepping tests."""
    return ElasticModel(pier(mesh_dir, mesh_size=0.2), MATERIAL, 2, axis=(0, 0, 1))


def step_response(model, scheme, rho_infinity=1.0, periods=2.5, steps_per_period=40):
    f1 = model.modal(1).frequencies_hz[0]
    dt = 1.0 / (f1 * steps_per_period)
    load = uniform_line_load(model)
    static = tip(model, model.solve_static(load))[0]
    solver = model.dynamic(dt, scheme, rho_infinity)
    solver.initialize(load)
    probe = model.point_locator(np.array([[0.0, 0.0, L]]))
    times, history = [0.0], [probe(solver.u)[0, 0]]
    for _ in range(int(periods * steps_per_period)):
        solver.step(load)
        times.append(solver.t)
        history.append(probe(solver.u)[0, 0])
    return f1, static, np.array(times), np.array(history), solver


def _crossing_frequency(times, signal, level):
    centred = signal - level
    up = np.flatnonzero((centred[:-1] < 0) & (centred[1:] >= 0))
    t = times[up] - centred[up] * (times[up + 1] - times[up]) / (centred[up + 1] - centred[up])
    return (len(t) - 1) / (t[-1] - t[0])


@pytest.mark.parametrize("scheme, rho_infinity", [("newmark", 1.0),
                                                  ("generalized_alpha", 0.8)])
def test_suddenly_applied_load_oscillates_about_static(dynamic_model, scheme, rho_infinity):
    """Peak = 2.025 x static (EB modal superposition) and the response is at f1."""
    f1, static, times, history, _ = step_response(dynamic_model, scheme, rho_infinity)
    ratio = history.max() / static
    expected = analytic.step_response_peak_ratio("uniform")
    # The peak sampled every T1/40 and the scheme's period error bound the ratio to ~1 %.
    assert ratio == pytest.approx(expected, rel=0.01)
    # Oscillation about the static deflection: the mean over whole periods is static.
    assert history.mean() == pytest.approx(static, rel=0.05)
    frequency = _crossing_frequency(times, history, static)
    # Average-acceleration period elongation (omega dt)^2/12 = 0.2 % at 40 steps per period.
    assert frequency == pytest.approx(f1, rel=0.01)


def test_rayleigh_damping_decay(mesh_dir):
    """Free decay of the step response: the logarithmic decrement gives zeta = a/(2w) + b w/2."""
    model = ElasticModel(pier(mesh_dir, mesh_size=0.2), MATERIAL, 2, axis=(0, 0, 1),
                         rayleigh_alpha=0.4, rayleigh_beta=2e-4)
    f1, static, times, history, _ = step_response(model, "newmark", periods=4.5)
    omega = 2 * math.pi * f1
    zeta = 0.4 / (2 * omega) + 2e-4 * omega / 2
    swing = history - static
    peaks = [i for i in range(1, len(swing) - 1) if swing[i - 1] < swing[i] > swing[i + 1]]
    amplitudes = swing[peaks]
    decrement = np.log(amplitudes[0] / amplitudes[-1]) / (len(amplitudes) - 1)
    measured = decrement / math.sqrt(4 * math.pi**2 + decrement**2)
    assert measured == pytest.approx(zeta, rel=0.1), f"zeta {measured:.4f} vs {zeta:.4f}"


def test_checkpoint_restore_repeats_a_window(dynamic_model):
    load = uniform_line_load(dynamic_model)
    solver = dynamic_model.dynamic(2e-3)
    solver.initialize(load)
    for _ in range(3):
        solver.step(load)
    state = solver.checkpoint()
    for _ in range(4):
        solver.step(load)
    first = solver.u.x.array.copy()
    solver.restore(state)
    assert solver.t == pytest.approx(state.time)
    for _ in range(4):
        solver.step(load)
    np.testing.assert_allclose(solver.u.x.array, first, rtol=0, atol=1e-15)


def test_dynamic_base_reaction_balances_inertia(dynamic_model):
    """Momentum balance F_base = F_applied - int rho a dx (undamped): checks the reaction
    bookkeeping in dynamics. a detJ is of degree 5 on P2 cells, so degree 8 is exact."""
    load = uniform_line_load(dynamic_model)
    solver = dynamic_model.dynamic(2e-3)
    solver.initialize(load)
    for _ in range(5):
        solver.step(load)
    force, _ = solver.base_reaction()
    applied, _ = dynamic_model.resultant(load)
    dx = ufl.Measure("dx", domain=dynamic_model.domain.mesh, metadata={"quadrature_degree": 8})
    inertia = np.array([COMM.allreduce(fem.assemble_scalar(fem.form(RHO * solver.a[i] * dx)),
                                       op=MPI.SUM) for i in range(3)])
    assert np.linalg.norm(force - (applied - inertia)) < 1e-6 * np.linalg.norm(applied)


def test_xdmf_fields_open_with_meshio(tmp_path, model):
    load = uniform_line_load(model)
    model.solve_static(load)
    with model.writer(tmp_path / "fields.xdmf") as writer:
        writer.write(0.0)
        writer.write(1.0)
    COMM.barrier()
    if COMM.rank != 0:
        return
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "fields.xdmf")) as reader:
        points, cells = reader.read_points_cells()
        t, point_data, cell_data = reader.read_data(1)
    assert cells[0].type == "tetra10" and len(cells[0].data) == model.num_cells
    assert t == 1.0
    assert set(point_data) == {"displacement"}
    assert set(cell_data) == {"von_mises_stress", "shear_stress", "shear_traction"}
    # The nodal values are the displacement dofs themselves.
    largest = model.u.vector.norm(PETSc.NormType.NORM_INFINITY)
    assert np.abs(point_data["displacement"]).max() == pytest.approx(largest, rel=1e-12)
    top = np.argmin(np.linalg.norm(points - [0, 0, L], axis=1))
    assert point_data["displacement"][top][0] == pytest.approx(tip(model)[0], rel=1e-3)
    # Bending stress at the clamped root: sigma = M c / I with M = q L^2 / 2.
    root = 1e4 * L**2 / 2 * (D / 2) / BEAM.section.second_moment
    assert 0.5 * root < cell_data["von_mises_stress"][0].max() < 1.5 * root


def test_xdmf_series_continues_after_a_resume(tmp_path, model):
    """A writer given resume_time keeps the frames up to it and appends after them; frames
    after it (written past the checkpoint before a crash) are dropped."""
    load = uniform_line_load(model)
    model.solve_static(load)
    path = tmp_path / "fields.xdmf"
    with model.writer(path) as writer:
        for t in (0.0, 1.0, 2.0):
            writer.write(t)
    first = model.u.x.array.copy()
    model.u.x.array[:] *= 2.0
    with model.writer(path, resume_time=1.0) as writer:
        writer.write(1.5)
    COMM.barrier()
    if COMM.rank != 0:
        return
    with meshio.xdmf.TimeSeriesReader(str(path)) as reader:
        reader.read_points_cells()
        times, tops = [], []
        for k in range(reader.num_steps):
            t, point_data, _ = reader.read_data(k)
            times.append(t)
            tops.append(np.abs(point_data["displacement"]).max())
    assert times == [0.0, 1.0, 1.5]
    assert tops[0] == pytest.approx(np.abs(first).max(), rel=1e-12)
    assert tops[2] == pytest.approx(2.0 * tops[0], rel=1e-12)
    # A file written before the frame times and centres were stored in the HDF5 continues
    # too (they are read back from the XDMF and the array shapes).
    import h5py

    with h5py.File(path.with_suffix(".h5"), "a") as h5:
        del h5["Time"]
        for group in h5["Function"].values():
            for data in group.values():
                del data.attrs["center"]
    with model.writer(path, resume_time=1.2) as writer:
        writer.write(2.5)
    text = path.read_text()
    assert re.findall(r'<Time Value="([^"]+)"/>', text) == ["0", "1", "2.5"]
    assert text.count('Center="Cell"') == 3 * 3 and text.count('Center="Node"') == 3
    # Without resume_time the series starts again.
    with model.writer(path) as writer:
        writer.write(3.0)
    with meshio.xdmf.TimeSeriesReader(str(path)) as reader:
        reader.read_points_cells()
        assert reader.num_steps == 1


def test_plane_strain_bar_tip_load(tmp_path):
    """2D bar (Turek-Hron size, 0.35 x 0.02 m) from the bar generator, plane strain, against
    EB + Timoshenko with E' = E/(1 - nu^2) and kappa = 5/6."""
    path, _ = cached_msh(tmp_path, "bar", length=0.35, thickness=0.02, mesh_size=0.005, order=2)
    model = ElasticModel(read_domain(path, COMM), Material(1.4e6, 0.4, 1000.0), 2)
    np.testing.assert_allclose(model.axis, [1.0, 0.0, 0.0], atol=1e-12)
    end = model.facet_set("tip")
    load = model.traction_load("tip", np.tile([0.0, 0.01 / end.total_area(), 0.0],
                                              (end.num_local, 1)))
    model.solve_static(load)
    deflection = model.point_locator(np.array([[0.35, 0.01, 0.0]]))(model.u)[0, 1]
    e_plane, shear_modulus, h = 1.4e6 / (1 - 0.4**2), 1.4e6 / 2.8, 0.02
    reference = (0.01 * 0.35**3 / (3 * e_plane * h**3 / 12)
                 + 0.01 * 0.35 / (5 / 6 * shear_modulus * h))
    assert abs(deflection / reference - 1) < 0.01
    force, _ = model.base_reaction(load)
    np.testing.assert_allclose(force, [0.0, 0.01, 0.0], atol=1e-12)
