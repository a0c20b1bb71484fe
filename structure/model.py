r"""Linear-elastic structure on a dolfinx mesh: static, dynamic and modal analyses.

This module, :mod:`structure.domain` and :mod:`structure.flow_reference` are the only ones that
touch dolfinx (0.5.2 API).

Problem statement. Find the displacement u in V (P1 or P2 Lagrange, vector valued) with
u = 0 on the fixed groups (the ``base``) such that for all test functions w

.. math::
    \int_\Omega \rho\, \ddot u \cdot w \,dx
    + \int_{\Gamma_w} m_a\, \ddot u_\perp \cdot w_\perp \,ds
    + \int_\Omega \sigma(u) : \varepsilon(w) \,dx
    = \int_\Omega f \cdot w \,dx + \int_{\Gamma} t \cdot w \,ds + \sum_j F_j \cdot w(x_j),

    \varepsilon(u) = \tfrac12 (\nabla u + \nabla u^T), \qquad
    \sigma(u) = 2\mu\, \varepsilon(u) + \lambda\, \mathrm{tr}\,\varepsilon(u)\, I,

with mu = E / (2(1 + nu)) and lambda = E nu / ((1 + nu)(1 - 2 nu)) (plane strain in 2D). The
optional added-mass term acts on the wetted surface, per unit area m_a, and only on the motion
perpendicular to the member axis (u_perp = u - (u . e) e). Rayleigh damping is
C = alpha_R M + beta_R K.

The matrices K and M are assembled once; each analysis factorises (or preconditions) its
operator once and reuses it: K for static solves, K_eff = c_K K + c_M M for the time stepping,
(K, M) in SLEPc shift-and-invert for the modes. Loads are PETSc vectors; surface tractions are
given as numpy arrays on a :class:`~structure.domain.FacetSet`.

References
----------
- The DOLFINx linear-elasticity demo (FEniCS/dolfinx ``python/demo/demo_elasticity.py``).
- Hughes, T. J. R. (2000). *The Finite Element Method*, Dover: chapters 7 and 9.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import ufl
from dolfinx import fem, geometry, la
from mpi4py import MPI
from petsc4py import PETSc

from structure.domain import Domain, FacetSet
from structure.time_schemes import scheme_parameters

#: Named PETSc option sets for the linear solves (``[structure] linear_solver``).
LINEAR_SOLVERS: dict[str, dict[str, object]] = {
    # MUMPS Cholesky (LDL^T; K, M and K_eff are symmetric positive definite once the clamped
    # rows and columns are replaced by the identity): exact to round-off, so serial and
    # parallel runs agree to ~1e-12; half the time of LU.
    "direct": {"ksp_type": "preonly", "pc_type": "cholesky",
               "pc_factor_mat_solver_type": "mumps"},
    # CG with smoothed-aggregation AMG on the rigid-body near-nullspace (the dolfinx demo).
    "iterative": {"ksp_type": "cg", "ksp_rtol": 1e-12, "ksp_max_it": 5000, "pc_type": "gamg",
                  "pc_gamg_coarse_eq_limit": 1000, "mg_levels_ksp_type": "chebyshev",
                  "mg_levels_pc_type": "jacobi", "mg_levels_esteig_ksp_type": "cg"},
}


@dataclass(frozen=True)
class Material:
    """Isotropic linear-elastic material: E (Pa), nu (-), rho (kg/m^3)."""

    youngs_modulus: float
    poisson_ratio: float
    density: float

    @property
    def shear_modulus(self) -> float:
        """mu = G = E / (2 (1 + nu)), Pa."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def lame_lambda(self) -> float:
        """lambda = E nu / ((1 + nu)(1 - 2 nu)), Pa."""
        nu = self.poisson_ratio
        return self.youngs_modulus * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))


@dataclass
class ModalResult:
    """Natural frequencies (Hz, ascending) and mode shapes (max |u| = 1)."""

    frequencies_hz: list[float]
    modes: list[fem.Function]
    method: str


@dataclass
class DynamicState:
    """A checkpoint of the time integrator (for implicit coupling iterations)."""

    time: float
    displacement: PETSc.Vec
    velocity: PETSc.Vec
    acceleration: PETSc.Vec
    load: PETSc.Vec


class ElasticModel:
    """A clamped linear-elastic body on a :class:`~structure.domain.Domain`.

    Parameters
    ----------
    domain
        Mesh with named groups.
    material
        E, nu and rho.
    degree
        Lagrange degree of the displacement (1 or 2). It must be at least the geometric
        degree of the mesh so that rigid motions, and hence the base moment, are exact.
    fixed
        Facet groups where u = 0.
    linear_solver
        A key of :data:`LINEAR_SOLVERS`.
    petsc_options
        Extra PETSc options, overriding the named set (keys without the leading dash).
    added_mass_per_area
        Added mass m_a on ``added_mass_group``, kg/m^2, acting on the motion perpendicular to
        the axis.
    rayleigh_alpha, rayleigh_beta
        Rayleigh damping C = alpha M + beta K (1/s and s).
    axis
        Member axis e (unit vector); by default the inward normal of the first fixed group.
    """

    def __init__(
        self,
        domain: Domain,
        material: Material,
        degree: int = 2,
        *,
        fixed: tuple[str, ...] = ("base",),
        linear_solver: str = "direct",
        petsc_options: dict | None = None,
        added_mass_per_area: float = 0.0,
        added_mass_group: str = "wetted_surface",
        rayleigh_alpha: float = 0.0,
        rayleigh_beta: float = 0.0,
        axis=None,
    ):
        if degree < domain.geometry_degree:
            raise ValueError(f"element degree {degree} is below the mesh's geometric degree "
                             f"{domain.geometry_degree}")
        if linear_solver not in LINEAR_SOLVERS:
            raise ValueError(f"unknown linear_solver {linear_solver!r}; known: "
                             f"{', '.join(LINEAR_SOLVERS)}")
        self.domain = domain
        self.material = material
        self.degree = degree
        self.comm: MPI.Comm = domain.comm
        self.rayleigh = (float(rayleigh_alpha), float(rayleigh_beta))
        self.solver_options = {**LINEAR_SOLVERS[linear_solver], **(petsc_options or {})}
        self._linear_solver = linear_solver
        self._facet_sets: dict[str, FacetSet] = {}
        self._ksps: dict[str, PETSc.KSP] = {}
        self._matrices: dict[str, PETSc.Mat] = {}
        #: Wall times (s) of matrix assembly and solver set-up (factorisation), by name.
        self.timings: dict[str, float] = {}
        self._dynamic_solver_info: dict = {}

        mesh = domain.mesh
        self.gdim = gdim = mesh.geometry.dim
        fdim = mesh.topology.dim - 1
        if degree == domain.geometry_degree:
            # Exactly the coordinate element (isoparametric): XDMF then writes the nodal
            # values as they are, with no interpolation (which needs a Newton pull-back on
            # curved cells).
            self.V = V = fem.FunctionSpace(mesh, mesh.ufl_domain().ufl_coordinate_element())
        else:
            self.V = V = fem.VectorFunctionSpace(mesh, ("Lagrange", degree))
        self.u = fem.Function(V, name="displacement")

        # -- boundary conditions: clamped fixed groups ------------------------------------------
        self.fixed = tuple(fixed)
        fixed_facets = np.unique(np.concatenate([domain.facets(g) for g in fixed]))
        self._fixed_blocks = fem.locate_dofs_topological(V, fdim, fixed_facets)
        self.bcs = [fem.dirichletbc(np.zeros(gdim, dtype=PETSc.ScalarType),
                                    self._fixed_blocks, V)]
        base = self.facet_set(fixed[0])
        self.base_centre = base.mean_point()
        self.axis = (-base.mean_normal() if axis is None
                     else np.asarray(axis, dtype=float) / np.linalg.norm(axis))

        # -- forms --------------------------------------------------------------------------------
        u, w = ufl.TrialFunction(V), ufl.TestFunction(V)
        mu = fem.Constant(mesh, PETSc.ScalarType(material.shear_modulus))
        lmbda = fem.Constant(mesh, PETSc.ScalarType(material.lame_lambda))
        rho = fem.Constant(mesh, PETSc.ScalarType(material.density))
        self._lambda = lmbda
        # A Constant, not literals: FFCx 0.5 fails on forms where literal zeros cancel terms.
        e = fem.Constant(mesh, np.asarray(self.axis[:gdim], dtype=PETSc.ScalarType))
        self._axis_ufl = e

        def epsilon(v):
            return ufl.sym(ufl.grad(v))

        def sigma(v):
            return 2.0 * mu * epsilon(v) + lmbda * ufl.tr(epsilon(v)) * ufl.Identity(gdim)

        def perpendicular(v):
            return v - ufl.dot(v, e) * e

        self._sigma = sigma
        self.added_mass_per_area = float(added_mass_per_area)
        m_a = fem.Constant(mesh, PETSc.ScalarType(self.added_mass_per_area))
        self._added_mass = m_a
        wet_tag = domain.groups.get(added_mass_group, (fdim, -1))[1]
        # Fixed quadrature degrees, so that the reaction form integrates exactly like the
        # matrices (on curved cells the integrands are not polynomial and UFL's estimate
        # would differ between a bilinear form and its action).
        curved = domain.geometry_degree - 1
        dx_k = ufl.Measure("dx", domain=mesh,
                           metadata={"quadrature_degree": 2 * (degree - 1) + 2 * curved})
        dx_m = ufl.Measure("dx", domain=mesh,
                           metadata={"quadrature_degree": 2 * degree + 2 * curved})
        ds_m = ufl.Measure("ds", domain=mesh, subdomain_data=domain.facet_tags,
                           metadata={"quadrature_degree": 2 * degree + 2 * curved})

        def mass(a, v):
            return rho * ufl.inner(a, v) * dx_m + \
                m_a * ufl.inner(perpendicular(a), perpendicular(v)) * ds_m(wet_tag)

        self._stiffness_form = fem.form(ufl.inner(sigma(u), epsilon(w)) * dx_k)
        self._mass_form = fem.form(mass(u, w))
        # Internal force K u + M a + C v = K (u + beta v) + M (a + alpha v), for reactions.
        self._u_bar = fem.Function(V)
        self._a_bar = fem.Function(V)
        self._internal_form = fem.form(
            ufl.inner(sigma(self._u_bar), epsilon(w)) * dx_k + mass(self._a_bar, w))
        self._body_force = fem.Constant(mesh, np.zeros(gdim, dtype=PETSc.ScalarType))
        self._body_form = fem.form(ufl.inner(self._body_force, w) * dx_m)

        index_map = V.dofmap.index_map
        self._bs = V.dofmap.index_map_bs
        self._num_owned_blocks = index_map.size_local
        self._num_local_entries = (index_map.size_local + index_map.num_ghosts) * self._bs
        coords = V.tabulate_dof_coordinates()[: index_map.size_local]
        self._lever = coords - self.base_centre  # (owned blocks, 3)
        owned_fixed = self._fixed_blocks[self._fixed_blocks < index_map.size_local]
        self._owned_fixed_blocks = owned_fixed
        self._tree = geometry.BoundingBoxTree(mesh, mesh.topology.dim)
        self._stress_outputs = None

    def set_added_mass(self, mass_per_area: float) -> None:
        """Change the added mass per unit area (kg/m^2) before the mass matrix is next used."""
        self.added_mass_per_area = float(mass_per_area)
        self._added_mass.value = self.added_mass_per_area
        for key in [k for k in self._matrices if k.startswith("M")]:
            self._matrices.pop(key).destroy()
        self._ksps.pop("mass", None)

    # -- sizes ------------------------------------------------------------------------------------
    @property
    def num_dofs(self) -> int:
        """Number of displacement unknowns over all ranks."""
        return self.V.dofmap.index_map.size_global * self._bs

    @property
    def num_cells(self) -> int:
        return self.domain.num_cells

    def facet_set(self, name: str) -> FacetSet:
        """The (cached) ordered :class:`FacetSet` of facet group ``name``."""
        if name not in self._facet_sets:
            self._facet_sets[name] = FacetSet(self.domain, name, self.V)
        return self._facet_sets[name]

    # -- loads ------------------------------------------------------------------------------------
    def zero_load(self) -> PETSc.Vec:
        """A zero load vector (ghosted PETSc vector on the displacement dofs)."""
        vec = la.create_petsc_vector(self.V.dofmap.index_map, self._bs)
        vec.set(0.0)
        return vec

    def _finish(self, vec: PETSc.Vec) -> PETSc.Vec:
        vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        vec.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        return vec

    def traction_load(self, group: str, traction: np.ndarray) -> PETSc.Vec:
        """Consistent nodal forces of a traction on the *local* facets of ``group``.

        ``traction`` is (num_local, 3) per facet or (num_local, nq, 3) per quadrature point,
        in the order of ``facet_set(group)`` on this rank (Pa).
        """
        vec = self.zero_load()
        values = self.facet_set(group).nodal_forces(traction, self._num_local_entries)
        with vec.localForm() as local:
            local.array[:] += values
        return self._finish(vec)

    def traction_load_global(self, group: str, traction: np.ndarray | None,
                             root: int = 0) -> PETSc.Vec:
        """As :meth:`traction_load`, from an array in *global* facet order on rank ``root``."""
        return self.traction_load(group, self.facet_set(group).distribute(traction, root))

    def body_load(self, force_density) -> PETSc.Vec:
        """Nodal forces of a uniform body force f (N/m^3), e.g. rho g for self-weight."""
        self._body_force.value[:] = np.asarray(force_density, dtype=float)[: self.gdim]
        vec = fem.petsc.assemble_vector(self._body_form)
        return self._finish(vec)

    def gravity_load(self, gravity) -> PETSc.Vec:
        """Self-weight rho g for an acceleration of gravity g (m/s^2, vector)."""
        return self.body_load(self.material.density * np.asarray(gravity, dtype=float))

    def nodal_load(self, points: np.ndarray, forces: np.ndarray) -> PETSc.Vec:
        """Point forces F_j (N) applied at the dof node nearest to each point x_j (m)."""
        vec = self.zero_load()
        points = np.atleast_2d(np.asarray(points, dtype=float))
        forces = np.atleast_2d(np.asarray(forces, dtype=float))
        coords = self._lever + self.base_centre
        array = vec.getArray()  # owned part
        for point, force in zip(points, forces, strict=True):
            distance = np.linalg.norm(coords - point, axis=1)
            best = int(np.argmin(distance)) if len(distance) else -1
            mine = (distance[best] if best >= 0 else np.inf, self.comm.rank)
            winner = self.comm.allreduce(mine, op=MPI.MIN)
            if winner[1] == self.comm.rank:
                array[best * self._bs:(best + 1) * self._bs] += force[: self._bs]
        vec.setArray(array)
        vec.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        return vec

    # -- matrices and solvers -----------------------------------------------------------------
    def stiffness_matrix(self) -> PETSc.Mat:
        """K with the clamped rows and columns replaced by the identity (assembled once)."""
        if "K" not in self._matrices:
            start = time.perf_counter()
            K = fem.petsc.assemble_matrix(self._stiffness_form, bcs=self.bcs, diagonal=1.0)
            K.assemble()
            self._matrices["K"] = K
            self.timings["stiffness_assembly_s"] = time.perf_counter() - start
        return self._matrices["K"]

    def mass_matrix(self, diagonal: float = 0.0) -> PETSc.Mat:
        """M with clamped rows and columns zeroed and ``diagonal`` on their diagonal."""
        key = f"M{diagonal}"
        if key not in self._matrices:
            M = fem.petsc.assemble_matrix(self._mass_form, bcs=self.bcs, diagonal=diagonal)
            M.assemble()
            self._matrices[key] = M
        return self._matrices[key]

    def _rigid_body_modes(self) -> PETSc.NullSpace:
        """Translations and rotations as the near-nullspace for GAMG."""
        x = self._lever
        n, bs = self._num_owned_blocks, self._bs
        modes = []
        if self.gdim == 3:
            columns = [(0, None), (1, None), (2, None),
                       ((0, 1, -1), (1, 0, 1)), ((1, 2, -1), (2, 1, 1)), ((2, 0, -1), (0, 2, 1))]
        else:
            columns = [(0, None), (1, None), ((0, 1, -1), (1, 0, 1))]
        for spec in columns:
            vec = self.zero_load()
            array = np.zeros((n, bs))
            if spec[1] is None:
                array[:, spec[0]] = 1.0
            else:
                (c1, x1, s1), (c2, x2, s2) = spec
                array[:, c1] = s1 * x[:, x1]
                array[:, c2] = s2 * x[:, x2]
            vec.setArray(array.ravel())
            modes.append(vec)
        la.orthonormalize(modes)
        return PETSc.NullSpace().create(vectors=modes, comm=self.comm)

    def make_solver(self, operator: PETSc.Mat, name: str) -> PETSc.KSP:
        """A KSP for ``operator`` with this model's PETSc options (prefix ``structure_<name>_``)."""
        prefix = f"structure_{name}_{id(self)}_"
        options = PETSc.Options()
        for key, value in self.solver_options.items():
            options[prefix + key] = value
        if self.solver_options.get("pc_type") == "gamg":
            operator.setNearNullSpace(self._rigid_body_modes())
        start = time.perf_counter()
        ksp = PETSc.KSP().create(self.comm)
        ksp.setOperators(operator)
        ksp.setOptionsPrefix(prefix)
        ksp.setFromOptions()
        ksp.setUp()  # the factorisation (or AMG hierarchy) happens here, once
        self.timings[f"{name}_setup_s"] = time.perf_counter() - start
        return ksp

    def _solver(self, name: str, operator_factory) -> PETSc.KSP:
        if name not in self._ksps:
            self._ksps[name] = self.make_solver(operator_factory(), name)
        return self._ksps[name]

    def solver_info(self) -> dict:
        """PETSc names of the linear solver: KSP, PC and factorisation package.

        Read from a solver already set up (static first, else dynamic), else from the options.
        """
        info = {"options": self._linear_solver}
        if "static" in self._ksps:
            info.update(self.describe(self._ksps["static"]))
        elif self._dynamic_solver_info:
            info.update(self._dynamic_solver_info)
        else:
            info.update(ksp=self.solver_options.get("ksp_type"),
                        pc=self.solver_options.get("pc_type"))
            if "pc_factor_mat_solver_type" in self.solver_options:
                info["factor_package"] = self.solver_options["pc_factor_mat_solver_type"]
        return info

    @staticmethod
    def describe(ksp: PETSc.KSP) -> dict:
        """KSP and PC type (and factorisation package) of a set-up solver."""
        pc = ksp.getPC()
        info = {"ksp": ksp.getType(), "pc": pc.getType()}
        if pc.getType() in ("lu", "cholesky"):
            info["factor_package"] = pc.getFactorSolverType()
        return info

    def apply_bc(self, rhs: PETSc.Vec) -> PETSc.Vec:
        """Zero the clamped entries of a right-hand side (homogeneous Dirichlet)."""
        fem.petsc.set_bc(rhs, self.bcs)
        return rhs

    # -- analyses -----------------------------------------------------------------------------
    def solve_static(self, load: PETSc.Vec) -> fem.Function:
        """Solve K u = F; the result is stored in (and returned as) :attr:`u`.

        The first call sets the solver up (factorises K); later calls reuse it.
        """
        ksp = self._solver("static", self.stiffness_matrix)
        rhs = self.apply_bc(load.copy())
        ksp.solve(rhs, self.u.vector)
        self._check(ksp, "static")
        self.u.x.scatter_forward()
        rhs.destroy()
        return self.u

    @staticmethod
    def _check(ksp: PETSc.KSP, name: str) -> None:
        if ksp.getConvergedReason() < 0:
            raise RuntimeError(f"{name} solve did not converge: reason "
                               f"{ksp.getConvergedReason()}, {ksp.getIterationNumber()} its")

    def modal(self, num_modes: int, tolerance: float = 1e-10) -> ModalResult:
        """Lowest natural frequencies from K x = omega^2 M x (SLEPc, shift-and-invert at 0).

        Clamped dofs carry K_ii = 1 and M_ii = 0, so their eigenvalues are infinite and never
        selected. The shift-and-invert solve is a MUMPS Cholesky factorisation of K.
        """
        from slepc4py import SLEPc

        eps = SLEPc.EPS().create(self.comm)
        eps.setOperators(self.stiffness_matrix(), self.mass_matrix(0.0))
        eps.setProblemType(SLEPc.EPS.ProblemType.GHEP)
        eps.setDimensions(num_modes)
        eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
        eps.setTarget(0.0)
        eps.setTolerances(tolerance, 500)
        st = eps.getST()
        st.setType(SLEPc.ST.Type.SINVERT)
        st.setShift(0.0)
        st_ksp = st.getKSP()
        st_ksp.setType("preonly")
        st_ksp.getPC().setType("cholesky")  # K - 0 M = K is symmetric positive definite
        st_ksp.getPC().setFactorSolverType("mumps")
        eps.setFromOptions()
        eps.solve()
        pairs = []
        for i in range(min(eps.getConverged(), num_modes)):
            vector = self.stiffness_matrix().createVecRight()
            eigenvalue = eps.getEigenpair(i, vector).real
            pairs.append((eigenvalue, vector))
        pairs.sort(key=lambda p: p[0])
        frequencies, modes = [], []
        for eigenvalue, vector in pairs:
            frequencies.append(float(np.sqrt(max(eigenvalue, 0.0)) / (2.0 * np.pi)))
            mode = fem.Function(self.V, name="mode_shape")
            vector.scale(1.0 / vector.norm(PETSc.NormType.NORM_INFINITY))
            vector.copy(mode.vector)
            mode.x.scatter_forward()
            modes.append(mode)
            vector.destroy()
        eps.destroy()
        return ModalResult(frequencies, modes,
                           "SLEPc Krylov-Schur, shift-and-invert at 0 (MUMPS Cholesky)")

    def dynamic(self, dt: float, scheme: str = "newmark",
                rho_infinity: float = 1.0) -> DynamicSolver:
        """A time integrator with its effective operator assembled and factorised once."""
        return DynamicSolver(self, dt, scheme, rho_infinity)

    def quasi_static(self, dt: float, relaxation: float = 1.0) -> QuasiStaticSolver:
        """Relaxed static solves, one per coupling window (a steady FSI fixed point)."""
        return QuasiStaticSolver(self, dt, relaxation)

    # -- post-processing ----------------------------------------------------------------------
    def _owned_blocks(self, vec: PETSc.Vec) -> np.ndarray:
        return vec.getArray(readonly=True).reshape(-1, self._bs)

    def _pad3(self, array: np.ndarray) -> np.ndarray:
        if array.shape[-1] == 3:
            return array
        out = np.zeros(array.shape[:-1] + (3,))
        out[..., : array.shape[-1]] = array
        return out

    def resultant(self, load: PETSc.Vec) -> tuple[np.ndarray, np.ndarray]:
        """Total force (N) and moment about the base centre (N m) of a load vector."""
        forces = self._pad3(self._owned_blocks(load))
        force = self.comm.allreduce(forces.sum(axis=0), op=MPI.SUM)
        moment = self.comm.allreduce(np.cross(self._lever, forces).sum(axis=0), op=MPI.SUM)
        return force, moment

    def base_reaction(self, load: PETSc.Vec, velocity: fem.Function | None = None,
                      acceleration: fem.Function | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Force (N) and moment about the base centre (N m) transmitted to the supports.

        For the current displacement :attr:`u` the nodal residual at the clamped dofs is
        r = F - (K u + C v + M a); its sum over those dofs is what the structure pushes into
        its foundation. In static equilibrium it equals the resultant of the applied load.
        (The support's reaction *on* the structure is its negative.)
        """
        alpha, beta = self.rayleigh
        self.u.vector.copy(self._u_bar.vector)
        self._a_bar.vector.set(0.0)
        if velocity is not None and beta != 0.0:
            self._u_bar.vector.axpy(beta, velocity.vector)
        if acceleration is not None:
            self._a_bar.vector.axpy(1.0, acceleration.vector)
        if velocity is not None and alpha != 0.0:
            self._a_bar.vector.axpy(alpha, velocity.vector)
        for f in (self._u_bar, self._a_bar):
            f.x.scatter_forward()
        internal = fem.petsc.assemble_vector(self._internal_form)
        internal.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        residual = self._owned_blocks(load) - self._owned_blocks(internal)
        internal.destroy()
        rows = self._owned_fixed_blocks
        forces = self._pad3(residual[rows])
        force = self.comm.allreduce(forces.sum(axis=0), op=MPI.SUM)
        moment = self.comm.allreduce(np.cross(self._lever[rows], forces).sum(axis=0),
                                     op=MPI.SUM)
        return force, moment

    def displacement_values(self) -> np.ndarray:
        """A copy of the local dof values of :attr:`u` (for checkpoints)."""
        return self.u.x.array.copy()

    def set_displacement_values(self, values: np.ndarray) -> None:
        """Set :attr:`u` from :meth:`displacement_values` (ghosts updated)."""
        self.u.x.array[:] = values
        self.u.x.scatter_forward()

    def point_locator(self, points: np.ndarray) -> PointEvaluator:
        """A reusable evaluator of functions of V at fixed physical points."""
        return PointEvaluator(self, points)

    def stress_fields(self) -> tuple[fem.Function, fem.Function, fem.Function]:
        r"""von Mises stress, shear stress magnitude and shear traction of :attr:`u` (DG0).

        .. math::
            \sigma_{vM} = \sqrt{\tfrac32\, s : s},\quad s = \sigma - \tfrac13 \mathrm{tr}
            \,\sigma\, I; \qquad
            \boldsymbol\tau = \sigma e - (e \cdot \sigma e)\, e, \quad \tau = |\boldsymbol\tau|

        tau is the transverse shear stress on cross-sections normal to the member axis e
        (for the vertical pier: sqrt(sigma_xz^2 + sigma_yz^2)). In 2D (plane strain) sigma_zz
        = lambda tr(epsilon) enters the von Mises stress.
        """
        if self._stress_outputs is None:
            mesh = self.domain.mesh
            Q = fem.FunctionSpace(mesh, ("DG", 0))
            W = fem.VectorFunctionSpace(mesh, ("DG", 0))
            stress = self._sigma(self.u)
            if self.gdim == 2:
                zz = self._lambda * ufl.tr(ufl.sym(ufl.grad(self.u)))
                full = ufl.as_matrix([[stress[0, 0], stress[0, 1], 0],
                                      [stress[1, 0], stress[1, 1], 0], [0, 0, zz]])
            else:
                full = stress
            deviator = full - ufl.tr(full) / 3.0 * ufl.Identity(3)
            von_mises = ufl.sqrt(1.5 * ufl.inner(deviator, deviator))
            e = self._axis_ufl
            traction = ufl.dot(stress, e)
            shear_vector = traction - ufl.dot(traction, e) * e
            points = Q.element.interpolation_points
            points = points() if callable(points) else points
            outputs = []
            for space, expr, name in ((Q, von_mises, "von_mises_stress"),
                                      (Q, ufl.sqrt(ufl.dot(shear_vector, shear_vector)),
                                       "shear_stress"),
                                      (W, shear_vector, "shear_traction")):
                outputs.append((fem.Function(space, name=name), fem.Expression(expr, points)))
            self._stress_outputs = outputs
        for function, expression in self._stress_outputs:
            function.interpolate(expression)
        return tuple(f for f, _ in self._stress_outputs)

    def max_abs(self, function: fem.Function) -> float:
        """Largest |value| of a function's owned dofs over all ranks.

        From the dof array, not ``function.vector.norm``: PETSc caches a vector's norms and
        only forgets them when the vector is changed through PETSc, which ``interpolate``
        (writing the array) does not do, so a norm taken once would be returned forever."""
        dofmap = function.function_space.dofmap
        owned = function.x.array[: dofmap.index_map.size_local * dofmap.index_map_bs]
        local = float(np.abs(owned).max()) if owned.size else 0.0
        return float(self.comm.allreduce(local, op=MPI.MAX))

    def writer(self, path: str | Path, resume_time: float | None = None) -> FieldWriter:
        """An XDMF writer of the displacement and stress fields (see :class:`FieldWriter`)."""
        return FieldWriter(self, path, resume_time=resume_time)


class PointEvaluator:
    """Evaluate functions at fixed points on all ranks (cells located once)."""

    def __init__(self, model: ElasticModel, points: np.ndarray):
        mesh = model.domain.mesh
        self.comm = model.comm
        self.points = np.atleast_2d(np.asarray(points, dtype=float))
        candidates = geometry.compute_collisions(model._tree, self.points)
        colliding = geometry.compute_colliding_cells(mesh, candidates, self.points)
        self._found = [i for i in range(len(self.points)) if len(colliding.links(i)) > 0]
        self._cells = [colliding.links(i)[0] for i in self._found]
        found_anywhere = self.comm.allreduce(
            np.isin(np.arange(len(self.points)), self._found).astype(int), op=MPI.SUM)
        if np.any(found_anywhere == 0):
            missing = self.points[found_anywhere == 0]
            raise ValueError(f"points outside the mesh: {missing.tolist()}")

    def __call__(self, function: fem.Function) -> np.ndarray:
        """Values (n_points, 3) on every rank (zero-padded in 2D)."""
        bs = function.function_space.dofmap.index_map_bs
        values = np.zeros((len(self.points), 3))
        owner = np.full(len(self.points), self.comm.size, dtype=np.int64)
        if self._found:
            local = function.eval(self.points[self._found], np.asarray(self._cells, np.int32))
            values[self._found, :bs] = np.asarray(local).reshape(len(self._found), bs)
            owner[self._found] = self.comm.rank
        # A point on a partition boundary is found by several ranks: take the lowest one.
        first = np.empty_like(owner)
        self.comm.Allreduce(owner, first, op=MPI.MIN)
        values[first != self.comm.rank] = 0.0
        total = np.empty_like(values)
        self.comm.Allreduce(values, total, op=MPI.SUM)
        return total


class _SolverState:
    """u, v, a (on the model's space), t and the last load of a structural integrator, with
    the in-memory checkpoint the implicit coupling repeats windows from."""

    model: ElasticModel

    def _start_at_rest(self) -> None:
        self.u = self.model.u
        self.v = fem.Function(self.model.V, name="velocity")
        self.a = fem.Function(self.model.V, name="acceleration")
        for f in (self.u, self.v, self.a):
            f.vector.set(0.0)
        self.t = 0.0
        self._load = self.model.zero_load()

    def checkpoint(self) -> DynamicState:
        """Copy of the state, to repeat a coupling window."""
        return DynamicState(self.t, self.u.vector.copy(), self.v.vector.copy(),
                            self.a.vector.copy(), self._load.copy())

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Copies of the local u, v, a and load values, for an on-disk checkpoint (serial)."""
        return {"u": self.u.x.array.copy(), "v": self.v.x.array.copy(),
                "a": self.a.x.array.copy(), "load": self._load.getArray().copy()}

    def set_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Return to :meth:`state_arrays` (the time is set separately)."""
        for name, function in (("u", self.u), ("v", self.v), ("a", self.a)):
            function.x.array[:] = arrays[name]
            function.x.scatter_forward()
        self._load.setArray(arrays["load"])

    def restore(self, state: DynamicState) -> None:
        """Return to a :meth:`checkpoint`."""
        self.t = state.time
        state.displacement.copy(self.u.vector)
        state.velocity.copy(self.v.vector)
        state.acceleration.copy(self.a.vector)
        state.load.copy(self._load)
        for f in (self.u, self.v, self.a):
            f.x.scatter_forward()


class DynamicSolver(_SolverState):
    r"""Generalised-alpha / Newmark integration of M a + C v + K u = F(t).

    The effective operator

    .. math::
        K_{eff} = \Big[\frac{1-\alpha_m}{\beta\Delta t^2}
                  + \frac{(1-\alpha_f)\gamma}{\beta\Delta t}\alpha_R\Big] M
                + \Big[(1-\alpha_f) + \frac{(1-\alpha_f)\gamma}{\beta\Delta t}\beta_R\Big] K

    is built and factorised once; a step costs two matrix-vector products and one
    back-substitution. See :mod:`structure.time_schemes` for the scheme.
    """

    def __init__(self, model: ElasticModel, dt: float, scheme: str = "newmark",
                 rho_infinity: float = 1.0):
        self.model = model
        self.dt = float(dt)
        self.parameters = p = scheme_parameters(scheme, rho_infinity)
        self.scheme = scheme
        alpha_r, beta_r = model.rayleigh
        gamma_over = (1.0 - p.alpha_f) * p.gamma / (p.beta * dt)
        c_mass = (1.0 - p.alpha_m) / (p.beta * dt**2) + gamma_over * alpha_r
        c_stiff = (1.0 - p.alpha_f) + gamma_over * beta_r
        self._K = model.stiffness_matrix()
        self._M = model.mass_matrix(0.0)
        operator = self._K.copy()
        operator.scale(c_stiff)
        operator.axpy(c_mass, self._M, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        self._ksp = model.make_solver(operator, f"dynamic_{scheme}")
        model._dynamic_solver_info = model.describe(self._ksp)
        self._start_at_rest()
        self._rhs = model.zero_load()
        self._work_m = model.zero_load()
        self._work_k = model.zero_load()

    def initialize(self, load: PETSc.Vec, t: float = 0.0) -> None:
        """Start at rest (u = v = 0) at time t under ``load``; a_0 solves M a_0 = F_0."""
        self.t = float(t)
        for f in (self.u, self.v):
            f.vector.set(0.0)
        load.copy(self._load)
        mass_ksp = self.model._solver("mass", lambda: self.model.mass_matrix(1.0))
        rhs = self.model.apply_bc(load.copy())
        mass_ksp.solve(rhs, self.a.vector)
        self.model._check(mass_ksp, "initial acceleration")
        rhs.destroy()
        for f in (self.u, self.v, self.a):
            f.x.scatter_forward()

    def step(self, load: PETSc.Vec) -> None:
        """Advance one step to t + dt with the load F(t + dt)."""
        p, dt = self.parameters, self.dt
        alpha_r, beta_r = self.model.rayleigh
        u, v, a = self.u.vector, self.v.vector, self.a.vector
        c1, c2, c3 = 1.0 / (p.beta * dt**2), 1.0 / (p.beta * dt), 0.5 / p.beta - 1.0
        # m_vec = (1-am)(c1 u + c2 v + c3 a) - am a
        m_vec = self._work_m
        m_vec.set(0.0)
        m_vec.maxpy([(1 - p.alpha_m) * c1, (1 - p.alpha_m) * c2,
                     (1 - p.alpha_m) * c3 - p.alpha_m], [u, v, a])
        # c_vec = (1-af)(g/(b dt) u + (g/b - 1) v + dt (g/(2b) - 1) a) - af v
        c_vec = self._work_k
        c_vec.set(0.0)
        c_vec.maxpy([(1 - p.alpha_f) * p.gamma / (p.beta * dt),
                     (1 - p.alpha_f) * (p.gamma / p.beta - 1.0) - p.alpha_f,
                     (1 - p.alpha_f) * dt * (0.5 * p.gamma / p.beta - 1.0)], [u, v, a])
        rhs = self._rhs
        # rhs = (1-af) F_{n+1} + af F_n + M (m_vec + aR c_vec) + K (bR c_vec - af u)
        load.copy(rhs)
        rhs.scale(1.0 - p.alpha_f)
        rhs.axpy(p.alpha_f, self._load)
        m_vec.axpy(alpha_r, c_vec)
        self._M.multAdd(m_vec, rhs, rhs)
        c_vec.scale(beta_r)
        c_vec.axpy(-p.alpha_f, u)
        self._K.multAdd(c_vec, rhs, rhs)
        self.model.apply_bc(rhs)
        # New displacement into m_vec's storage, then update a and v.
        u_new = self._work_m
        self._ksp.solve(rhs, u_new)
        self.model._check(self._ksp, "dynamic")
        # a_{n+1} = c1 (u_{n+1} - u_n) - c2 v_n - c3 a_n
        a_new = self._work_k
        a_new.set(0.0)
        a_new.maxpy([c1, -c1, -c2, -c3], [u_new, u, v, a])
        # v_{n+1} = v_n + dt ((1 - gamma) a_n + gamma a_{n+1})
        v.axpy(dt * (1.0 - p.gamma), a)
        v.axpy(dt * p.gamma, a_new)
        u_new.copy(u)
        a_new.copy(a)
        load.copy(self._load)
        for f in (self.u, self.v, self.a):
            f.x.scatter_forward()
        self.t += dt

    def base_reaction(self) -> tuple[np.ndarray, np.ndarray]:
        """Force and moment transmitted to the supports at the current time (see
        :meth:`ElasticModel.base_reaction`), inertia and damping included."""
        return self.model.base_reaction(self._load, self.v, self.a)



class QuasiStaticSolver(_SolverState):
    r"""Under-relaxed static solves, one per coupling window, for a steady coupled state.

    .. math::
        u_{n+1} = u_n + \omega\,(K^{-1} F_{n+1} - u_n)

    With ω = 1 each window is the quasi-static response to its load. A steady fluid–structure
    benchmark (Turek & Hron 2006, FSI1) converges to the same fixed point u = K⁻¹F(u) from
    any ω in (0, 1]; ω < 1 keeps the staggered iteration stable when the load falls steeply as
    the structure deflects (the partitioned fixed-point iteration converges only when
    |ω (1 + g) − 1| < 1 for a load feedback gain g), and plays the part of the structure's
    missing inertia. It has the interface of :class:`DynamicSolver` that the coupling uses (v
    and a stay zero).
    """

    def __init__(self, model: ElasticModel, dt: float, relaxation: float = 1.0):
        if not 0.0 < relaxation <= 1.0:
            raise ValueError(f"relaxation must be in (0, 1], got {relaxation}")
        self.model = model
        self.dt = float(dt)
        self.relaxation = float(relaxation)
        self._start_at_rest()
        self._previous = model.zero_load()
        #: |u_{n+1} − u_n| / |u_{n+1}| of the last step: how far from the fixed point.
        self.last_update_rel = float("nan")

    def initialize(self, load: PETSc.Vec, t: float = 0.0) -> None:
        """Start undeformed at time t, remembering ``load``."""
        self.t = float(t)
        self.u.vector.set(0.0)
        self.u.x.scatter_forward()
        load.copy(self._load)

    def step(self, load: PETSc.Vec) -> None:
        """One window: u += ω (K⁻¹ F − u), then t += dt."""
        self.u.vector.copy(self._previous)
        self.model.solve_static(load)
        if self.relaxation < 1.0:
            # u = ω u* + (1 − ω) u_prev
            self.u.vector.scale(self.relaxation)
            self.u.vector.axpy(1.0 - self.relaxation, self._previous)
            self.u.x.scatter_forward()
        size = self.u.vector.norm()
        self._previous.axpy(-1.0, self.u.vector)
        self.last_update_rel = self._previous.norm() / size if size > 0.0 else 0.0
        load.copy(self._load)
        self.t += self.dt

    def base_reaction(self) -> tuple[np.ndarray, np.ndarray]:
        return self.model.base_reaction(self._load)


#: Node order of VTK/XDMF higher-order cells, from basix (dolfinx) local node order.
_XDMF_CELLS = {
    # (cell name, geometric degree): (XDMF topology type, permutation)
    ("tetrahedron", 1): ("Tetrahedron", [0, 1, 2, 3]),
    ("tetrahedron", 2): ("Tetrahedron_10", [0, 1, 2, 3, 9, 6, 8, 7, 5, 4]),
    ("triangle", 1): ("Triangle", [0, 1, 2]),
    ("triangle", 2): ("Triangle_6", [0, 1, 2, 5, 3, 4]),
}


class FieldWriter:
    """XDMF 3 + HDF5 time series of ``displacement``, ``von_mises_stress``, ``shear_stress``
    and ``shear_traction``; opens in ParaView (the "Xdmf3 Reader").

    The data are gathered to rank 0 and written there with h5py, on the curved (second-order)
    geometry as it is. Nodal fields live on the geometry nodes (the displacement space is the
    coordinate element), cell fields (DG0) on the cells. dolfinx's own ``XDMFFile`` is not
    used: in 0.5.2 it pulls nodes back through a Newton iteration that fails on coarse
    curved meshes. Collective: every rank must call :meth:`write`.

    With ``resume_time`` an earlier series on the same mesh continues: its frames at times
    ``<= resume_time`` are kept, later ones dropped, and new frames follow them (a resumed run's
    fields are then the whole run's). Without it, or when the file holds another mesh or no
    frame times (written before they were stored), a new series replaces the file.
    """

    def __init__(self, model: ElasticModel, path: str | Path, *,
                 resume_time: float | None = None):
        self.model = model
        self.comm = model.comm
        self.path = Path(path)
        self.h5_path = self.path.with_suffix(".h5")
        mesh = model.domain.mesh
        tdim = mesh.topology.dim
        self._num_owned_cells = mesh.topology.index_map(tdim).size_local
        geometry = mesh.geometry.dofmap.array.reshape(len(mesh.geometry.dofmap), -1)
        geometry = geometry[: self._num_owned_cells]
        cell_name = mesh.topology.cell_type.name
        self._topology_type, perm = _XDMF_CELLS[(cell_name, model.domain.geometry_degree)]
        input_index = np.asarray(mesh.geometry.input_global_indices, dtype=np.int64)
        self._nodes, first = np.unique(geometry.ravel(), return_index=True)
        # One (cell, local node) per geometry node, to read nodal values off the dofmap.
        self._node_cell, self._node_local = np.divmod(first, geometry.shape[1])
        keys = input_index[self._nodes]
        x = np.zeros((len(self._nodes), 3))
        x[:, : mesh.geometry.dim] = mesh.geometry.x[self._nodes, : mesh.geometry.dim]
        parts = self.comm.gather((keys, x, input_index[geometry][:, perm]), root=0)
        self._times: list[float] = []
        self._fields: dict[str, tuple[str, int]] = {}
        if model.degree == model.domain.geometry_degree:
            self._nodal_space = model.V
            self._interpolated = None
        else:
            self._nodal_space = fem.FunctionSpace(mesh, mesh.ufl_domain().ufl_coordinate_element())
            self._interpolated = fem.Function(self._nodal_space)
        if self.comm.rank == 0:
            import h5py

            all_keys = np.concatenate([p[0] for p in parts])
            unique, index = np.unique(all_keys, return_index=True)
            self._num_nodes = len(unique)
            self._key_order = [np.searchsorted(unique, p[0]) for p in parts]
            coordinates = np.concatenate([p[1] for p in parts])[index]
            topology = np.searchsorted(unique, np.concatenate([p[2] for p in parts]))
            self._num_cells = len(topology)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            topology = topology.astype(np.int64)
            if resume_time is None or not self._continue(coordinates, topology, resume_time):
                with h5py.File(self.h5_path, "w") as h5:
                    h5["Mesh/geometry"] = coordinates
                    h5["Mesh/topology"] = topology

    def _continue(self, coordinates: np.ndarray, topology: np.ndarray,
                  resume_time: float) -> bool:
        """Keep the frames at t <= resume_time of the series already in the file (rank 0);
        False when there is none on this mesh to continue."""
        import h5py

        if not self.h5_path.exists():
            return False
        try:
            return self._continue_file(h5py, coordinates, topology, resume_time)
        except OSError:  # damaged by the crash that is being resumed from: start again
            return False

    def _continue_file(self, h5py, coordinates: np.ndarray, topology: np.ndarray,
                       resume_time: float) -> bool:
        with h5py.File(self.h5_path, "a") as h5:
            if "Mesh/topology" not in h5 or not (
                    h5["Mesh/topology"].shape == topology.shape
                    and np.array_equal(h5["Mesh/topology"][...], topology)
                    and np.array_equal(h5["Mesh/geometry"][...], coordinates)):
                return False
            if "Time" in h5:
                times = h5["Time"][...]
            elif self.path.exists():  # written before the times went into the HDF5 file
                times = np.array([float(t) for t in re.findall(
                    r'<Time Value="([^"]+)"/>', self.path.read_text())])
            else:
                return False
            # The XDMF's times are rounded to 12 digits: a frame at the resume time stays.
            keep = int(np.searchsorted(times, resume_time + 1e-9 * max(1.0, abs(resume_time)),
                                       side="right"))
            for name, group in h5.get("Function", {}).items():
                for step in [k for k in group if int(k) >= keep]:
                    del group[step]
                if keep:
                    data = group[str(keep - 1)]
                    # Files from before the centre was stored: only the displacement is
                    # nodal in what write() writes.
                    centre = data.attrs.get("center",
                                            "Node" if name == "displacement" else "Cell")
                    self._fields[name] = (str(centre), data.shape[1])
            if "Time" in h5:
                del h5["Time"]
            h5["Time"] = times[:keep]
            self._times = [float(t) for t in times[:keep]]
        self._write_xml()
        return True

    def _nodal_values(self, function: fem.Function) -> np.ndarray:
        space = function.function_space
        if space is not self._nodal_space and space is self.model.V and self._interpolated:
            self._interpolated.interpolate(function)
            function, space = self._interpolated, self._nodal_space
        bs = space.dofmap.index_map_bs
        cell_dofs = space.dofmap.list.array.reshape(-1, space.dofmap.cell_dofs(0).size)
        dofs = cell_dofs[self._node_cell, self._node_local]
        values = function.x.array.reshape(-1, bs)[dofs]
        out = np.zeros((len(dofs), 3 if bs > 1 else 1))
        out[:, :bs] = values
        return out

    def _cell_values(self, function: fem.Function) -> np.ndarray:
        space = function.function_space
        bs = space.dofmap.index_map_bs
        dofs = space.dofmap.list.array.reshape(-1, space.dofmap.cell_dofs(0).size)
        values = function.x.array.reshape(-1, bs)[dofs[: self._num_owned_cells, 0]]
        out = np.zeros((len(values), 3 if bs > 1 else 1))
        out[:, :bs] = values
        return out

    def write_functions(self, functions: list[fem.Function], t: float) -> None:
        """Write nodal (Lagrange, the displacement's space) or cell (DG0) functions at t."""
        gathered = []
        for function in functions:
            degree = function.function_space.ufl_element().degree()
            centre = "Cell" if degree == 0 else "Node"
            values = self._cell_values(function) if centre == "Cell" else \
                self._nodal_values(function)
            gathered.append((function.name, centre, self.comm.gather(values, root=0)))
        if self.comm.rank != 0:
            return
        import h5py

        step = len(self._times)
        self._times.append(float(t))
        with h5py.File(self.h5_path, "a") as h5:
            for name, centre, parts in gathered:
                if centre == "Node":
                    data = np.zeros((self._num_nodes, parts[0].shape[1]))
                    for order, part in zip(self._key_order, parts, strict=True):
                        data[order] = part
                else:
                    data = np.concatenate(parts)
                h5[f"Function/{name}/{step}"] = data
                h5[f"Function/{name}/{step}"].attrs["center"] = centre
                self._fields[name] = (centre, data.shape[1])
            if "Time" in h5:
                del h5["Time"]
            h5["Time"] = np.asarray(self._times)
        self._write_xml()

    def write(self, t: float) -> None:
        """Write the displacement and the stress fields of the model's current state."""
        self.write_functions([self.model.u, *self.model.stress_fields()], t)

    def write_function(self, function: fem.Function, t: float) -> None:
        self.write_functions([function], t)

    def _write_xml(self) -> None:
        h5 = self.h5_path.name
        nodes_per_cell = {"Tetrahedron": 4, "Tetrahedron_10": 10, "Triangle": 3,
                          "Triangle_6": 6}[self._topology_type]
        mesh = (f'<Topology TopologyType="{self._topology_type}" '
                f'NumberOfElements="{self._num_cells}" NodesPerElement="{nodes_per_cell}">'
                f'<DataItem Dimensions="{self._num_cells} {nodes_per_cell}" NumberType="Int" '
                f'Precision="8" Format="HDF">{h5}:/Mesh/topology</DataItem></Topology>'
                f'<Geometry GeometryType="XYZ"><DataItem Dimensions="{self._num_nodes} 3" '
                f'Format="HDF">{h5}:/Mesh/geometry</DataItem></Geometry>')
        grids = []
        for step, t in enumerate(self._times):
            attributes = []
            for name, (centre, width) in self._fields.items():
                rows = self._num_nodes if centre == "Node" else self._num_cells
                kind = "Vector" if width == 3 else "Scalar"
                attributes.append(
                    f'<Attribute Name="{name}" AttributeType="{kind}" Center="{centre}">'
                    f'<DataItem Dimensions="{rows} {width}" Format="HDF">'
                    f'{h5}:/Function/{name}/{step}</DataItem></Attribute>')
            grids.append(f'<Grid Name="step_{step}" GridType="Uniform">{mesh}'
                         f'<Time Value="{t:.12g}"/>{"".join(attributes)}</Grid>')
        text = ('<?xml version="1.0"?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n'
                '<Xdmf Version="3.0" xmlns:xi="http://www.w3.org/2001/XInclude"><Domain>'
                '<Grid Name="structure" GridType="Collection" CollectionType="Temporal">\n'
                + "\n".join(grids) + "\n</Grid></Domain></Xdmf>\n")
        self.path.write_text(text)

    def close(self) -> None:
        """Nothing stays open between writes; kept for the context-manager protocol."""

    def __enter__(self) -> FieldWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
