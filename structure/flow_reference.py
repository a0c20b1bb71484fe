r"""A finite-element reference solution of the DFG 2D-1 benchmark: the split of its drag.

Schäfer & Turek (1996) publish the drag coefficient of the steady channel flow at Re = 20
(cD = 5.57-5.59), not how it divides between pressure and friction. The SPH runs give both
parts (``metrics.bodies.<body>.cd_pressure`` and ``cd_viscous``) and their parts move in
opposite directions as dp falls, so the question of which part the SPH gets wrong needs a
reference split. This module computes one: the steady incompressible Navier-Stokes equations
with Taylor-Hood (P2-P1) elements, solved by Newton's method, on the channel meshed by
:func:`meshes.channel.dfg_channel_msh`. Its total cD and cL and the pressure difference
across the cylinder are checked against the published values (tests/test_flow_reference.py),
and the split converges with the mesh; only then is it used to judge the SPH's parts.

Problem (ρ = 1; the benchmark's ν = 1e-3 m²/s). Find (u, p) with

.. math::
    \int_\Omega \nu\, \nabla u : \nabla v + (\nabla u\, u) \cdot v - p\, \nabla\cdot v
    - q\, \nabla\cdot u \,dx = 0

for all (v, q), u = (4 U_m y (H - y)/H^2, 0) on the inflow (U_m = 0.3 m/s), u = 0 on the walls
and the cylinder, and the "do-nothing" outflow ν ∂u/∂n - p n = 0 that this form makes natural.

Forces on the cylinder, with n the normal out of the fluid (into the cylinder):

.. math::
    F = \oint_S (p\, n - \nu\, \nabla u\, n) \,ds, \qquad
    F_p = \oint_S p\, n \,ds, \qquad F_v = -\oint_S \nu\, \nabla u\, n \,ds,

the benchmark's ∮(ρν ∂u_t/∂n n_y - p n_x) for the drag, since ∇u = ∂u/∂n ⊗ n on a no-slip
wall. The total is also taken as the residual of the weak form tested with a velocity that is
(1, 0) or (0, 1) on the cylinder and zero elsewhere (John 2004, *Int. J. Numer. Meth. Fluids*
44: the volume form, more accurate than the surface integral). Coefficients are
c = 2 F / (ρ Ū² D) with the mean inflow speed Ū = 2 U_m / 3.

This module, :mod:`structure.domain` and :mod:`structure.model` are the only ones that touch
dolfinx. It lives here, not in ``fluid/``, for that reason only: it shares nothing with the
elastic model.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import ufl
from dolfinx import fem, geometry
from dolfinx.cpp.mesh import entities_to_geometry
from dolfinx.fem.petsc import NonlinearProblem
from dolfinx.nls.petsc import NewtonSolver
from mpi4py import MPI
from petsc4py import PETSc

from structure.domain import read_domain

#: The benchmark's parameters (Schäfer & Turek 1996, case 2D-1)
DFG_2D_1 = {"nu": 1.0e-3, "u_max": 0.3, "height": 0.41, "diameter": 0.1,
            "center": (0.2, 0.2)}


@dataclass(frozen=True)
class ChannelFlowForces:
    """The cylinder's force coefficients of one steady solution, and what it was solved on."""

    cd: float             # the volume (residual) form
    cl: float
    cd_surface: float     # the surface integral, F_p + F_v
    cl_surface: float
    cd_pressure: float
    cd_viscous: float
    delta_p: float | None  # p(x_c - R, y_c) - p(x_c + R, y_c); None behind a bar
    cells: int
    dofs: int
    newton_iterations: int
    probe_pressure: tuple[float, ...] = ()   # p at the ``pressure_probes`` asked for
    probe_velocity: tuple[tuple[float, float], ...] = ()  # u there
    # With a bar (the mesh's group ``bar``), its own load in kinematic units (force / ρ per
    # unit depth): the force (x, y), the moment about ``bar_root`` and, per strip between
    # consecutive ``bar_strip_edges`` in x, the force (x, y) on its upper face (y above the
    # root's) and on its lower face: (fx_upper, fy_upper, fx_lower, fy_lower)
    bar_force: tuple[float, float] | None = None
    bar_root_moment: float | None = None
    bar_strip_force: tuple[tuple[float, float, float, float], ...] = ()

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def solve_dfg_channel(msh: str | Path, *, nu: float = DFG_2D_1["nu"],
                      u_max: float = DFG_2D_1["u_max"], height: float = DFG_2D_1["height"],
                      diameter: float = DFG_2D_1["diameter"],
                      center: tuple[float, float] = DFG_2D_1["center"],
                      pressure_probes: np.ndarray | None = None,
                      bar_root: tuple[float, float] | None = None,
                      bar_strip_edges: np.ndarray | None = None,
                      bar_deflection: tuple[np.ndarray, np.ndarray] | None = None,
                      comm: MPI.Comm = MPI.COMM_WORLD) -> ChannelFlowForces:
    """Steady channel flow past the body on the mesh ``msh`` (named groups ``inflow``,
    ``outflow``, ``walls``, ``cylinder`` and, for Turek & Hron's body, ``bar``); the body's
    force coefficients, and the pressure and velocity at the (n, 2) points ``pressure_probes``
    if given (each must lie in the fluid mesh). With a bar, also its own load (its force, its
    moment about ``bar_root`` and their strips between ``bar_strip_edges``; see
    :class:`ChannelFlowForces`). ``bar_deflection`` = (x, w) bends the bar first: see
    :func:`bend_bar`."""
    domain = read_domain(msh, comm)
    mesh = domain.mesh
    body = ("cylinder", "bar") if domain.has_group("bar") else ("cylinder",)
    if bar_deflection is not None:
        bend_bar(domain, *bar_deflection)
    fdim = mesh.topology.dim - 1
    velocity = ufl.VectorElement("Lagrange", mesh.ufl_cell(), 2)
    pressure = ufl.FiniteElement("Lagrange", mesh.ufl_cell(), 1)
    space = fem.FunctionSpace(mesh, ufl.MixedElement([velocity, pressure]))
    velocity_space, _ = space.sub(0).collapse()

    def velocity_bc(values, groups: tuple[str, ...]) -> fem.DirichletBCMetaClass:
        g = fem.Function(velocity_space)
        g.interpolate(values)
        facets = np.concatenate([domain.facets(name) for name in groups])
        dofs = fem.locate_dofs_topological((space.sub(0), velocity_space), fdim, facets)
        return fem.dirichletbc(g, dofs, space.sub(0))

    def inflow(x: np.ndarray) -> np.ndarray:
        return np.vstack((4.0 * u_max * x[1] * (height - x[1]) / height**2, 0.0 * x[0]))

    def still(x: np.ndarray) -> np.ndarray:
        return np.zeros((2, x.shape[1]))

    bcs = [velocity_bc(inflow, ("inflow",)), velocity_bc(still, ("walls", *body))]
    state = fem.Function(space)
    u, p = ufl.split(state)
    v, q = ufl.TestFunctions(space)
    residual = (nu * ufl.inner(ufl.grad(u), ufl.grad(v)) + ufl.dot(ufl.grad(u) * u, v)
                - p * ufl.div(v) - q * ufl.div(u)) * ufl.dx

    problem = NonlinearProblem(residual, state, bcs=bcs)
    newton = NewtonSolver(comm, problem)
    newton.convergence_criterion = "incremental"
    newton.rtol, newton.atol, newton.max_it = 1e-11, 1e-13, 30
    ksp = newton.krylov_solver
    options = PETSc.Options()
    prefix = ksp.getOptionsPrefix()
    for key, value in {"ksp_type": "preonly", "pc_type": "lu",
                       "pc_factor_mat_solver_type": "mumps"}.items():
        options[f"{prefix}{key}"] = value
    ksp.setFromOptions()
    iterations, converged = newton.solve(state)
    if not converged:
        raise RuntimeError(f"Newton did not converge in {newton.max_it} iterations on {msh}")

    mean_speed = 2.0 * u_max / 3.0
    scale = 2.0 / (mean_speed**2 * diameter)
    n = ufl.FacetNormal(mesh)
    boundary = ufl.Measure("ds", domain=mesh, subdomain_data=domain.facet_tags)
    ds = boundary(tuple(domain.tag(name) for name in body))

    def total(form) -> float:
        compiled = form if isinstance(form, fem.FormMetaClass) else fem.form(form)
        return comm.allreduce(fem.assemble_scalar(compiled), op=MPI.SUM)

    parts = {}
    for axis in (0, 1):
        parts[("p", axis)] = scale * total(p * n[axis] * ds)
        parts[("v", axis)] = -scale * total(nu * ufl.dot(ufl.grad(u) * n, _unit(axis)) * ds)
    bar = {} if len(body) == 1 else _bar_load(
        p * n - nu * ufl.grad(u) * n, boundary(domain.tag("bar")), mesh, total,
        bar_root, bar_strip_edges)

    volume = []
    for axis in (0, 1):
        # a velocity (1, 0) or (0, 1) on the cylinder's dofs and zero elsewhere
        probe = fem.Function(space)
        dofs = fem.locate_dofs_topological((space.sub(0).sub(axis),
                                            velocity_space.sub(axis).collapse()[0]),
                                           fdim, np.concatenate([domain.facets(name)
                                                                 for name in body]))[0]
        probe.x.array[dofs] = 1.0
        probe.x.scatter_forward()
        tested = ufl.replace(residual, {v: ufl.split(probe)[0], q: ufl.split(probe)[1]})
        volume.append(-scale * total(tested))

    pressure_field = state.sub(1).collapse()
    radius = 0.5 * diameter
    delta_p = None
    if len(body) == 1:
        stagnation = _point_values(pressure_field, np.array([[center[0] - radius, center[1]],
                                                              [center[0] + radius, center[1]]]),
                                   comm)
        delta_p = float(stagnation[0] - stagnation[1])
    probes = () if pressure_probes is None else tuple(
        float(value) for value in _point_values(pressure_field, pressure_probes, comm))
    velocities = () if pressure_probes is None else tuple(zip(*(
        (float(value) for value in _point_values(state.sub(0).sub(axis).collapse(),
                                                 pressure_probes, comm))
        for axis in (0, 1)), strict=True))
    return ChannelFlowForces(
        cd=volume[0], cl=volume[1],
        cd_surface=parts[("p", 0)] + parts[("v", 0)],
        cl_surface=parts[("p", 1)] + parts[("v", 1)],
        cd_pressure=parts[("p", 0)], cd_viscous=parts[("v", 0)],
        delta_p=delta_p,
        cells=domain.num_cells,
        dofs=space.dofmap.index_map.size_global * space.dofmap.index_map_bs,
        newton_iterations=int(iterations), probe_pressure=probes, probe_velocity=velocities,
        **bar)


def bend_bar(domain, xs: np.ndarray, ws: np.ndarray, blend_distance: float = 0.05) -> None:
    """Move the mesh's nodes so that the bar's faces are displaced across the flow by w(x)
    (linear between the samples (``xs``, ``ws``), 0 before the first, w at the last beyond
    it), and the fluid around them by w(x) b(r), r the distance from the straight bar and
    b = (1 - s)² (1 + 2 s), s = r / ``blend_distance``, a smooth step from 1 to 0. Moving
    nodes rather than meshing the bent bar keeps the mesh's connectivity, so that a small
    bend changes the solution smoothly (a new mesh changes the lift by about 2 % at D/20)."""
    mesh = domain.mesh
    fdim = mesh.topology.dim - 1
    mesh.topology.create_connectivity(fdim, mesh.topology.dim)
    nodes = entities_to_geometry(mesh._mesh, fdim, domain.facets("bar"), False).ravel()
    x = mesh.geometry.x
    low = domain.comm.allreduce(x[nodes, :2].min(axis=0, initial=np.inf), op=MPI.MIN)
    high = domain.comm.allreduce(x[nodes, :2].max(axis=0, initial=-np.inf), op=MPI.MAX)
    gap = np.maximum(np.maximum(low - x[:, :2], x[:, :2] - high), 0.0)
    s = np.minimum(np.hypot(gap[:, 0], gap[:, 1]) / blend_distance, 1.0)
    w = np.interp(x[:, 0], xs, ws, left=0.0, right=ws[-1])
    x[:, 1] += w * (1.0 - s) ** 2 * (1.0 + 2.0 * s)


def _bar_load(traction, ds, mesh, total, root, strip_edges) -> dict:
    """The bar's force ∮ t ds, its moment ∮ (r - r_root) × t ds about ``root`` and the force
    on each face's strips of x between consecutive ``strip_edges``, for the traction
    t = p n - ν ∇u n on the bar (n out of the fluid: the force the fluid exerts on the bar,
    per unit density)."""
    if root is None:
        raise ValueError("a mesh with a bar needs bar_root, the point its moment is taken about")
    x = ufl.SpatialCoordinate(mesh)
    moment = (x[0] - root[0]) * traction[1] - (x[1] - root[1]) * traction[0]
    edges = np.asarray([] if strip_edges is None else strip_edges, dtype=float)
    upper = ufl.conditional(ufl.ge(x[1], root[1]), 1.0, 0.0)
    start, end = fem.Constant(mesh, 0.0), fem.Constant(mesh, 0.0)  # one compiled form per part
    inside = ufl.conditional(ufl.And(ufl.ge(x[0], start), ufl.lt(x[0], end)), 1.0, 0.0)
    parts = [fem.form(inside * side * traction[axis] * ds)
             for side in (upper, 1.0 - upper) for axis in (0, 1)]
    strips = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        start.value, end.value = a, b
        strips.append(tuple(total(part) for part in parts))
    return {"bar_force": (total(traction[0] * ds), total(traction[1] * ds)),
            "bar_root_moment": total(moment * ds), "bar_strip_force": tuple(strips)}


def _unit(axis: int) -> ufl.core.expr.Expr:
    return ufl.as_vector([1.0 if i == axis else 0.0 for i in range(2)])


def _point_values(field: fem.Function, points: np.ndarray, comm: MPI.Comm) -> np.ndarray:
    """A scalar field's values at the (n, 2) ``points``; ValueError for one outside the mesh."""
    mesh = field.function_space.mesh
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    padded = np.column_stack([points, np.zeros(len(points))])
    tree = geometry.BoundingBoxTree(mesh, mesh.topology.dim)
    cells = geometry.compute_colliding_cells(
        mesh, geometry.compute_collisions(tree, padded), padded)
    values = np.full(len(points), -np.inf)
    for i, point in enumerate(padded):
        links = cells.links(i)
        if len(links):
            values[i] = field.eval(point, links[:1])[0]
    gathered = np.empty_like(values)
    comm.Allreduce(values, gathered, op=MPI.MAX)
    values = gathered
    if not np.all(np.isfinite(values)):
        outside = points[~np.isfinite(values)]
        raise ValueError(f"{len(outside)} point(s) lie outside the fluid mesh, the first at "
                         f"{outside[0].tolist()}")
    return values
