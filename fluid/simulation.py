"""The fluid Simulation: rate evaluation, time stepping, guard and state for checkpoints.

The Simulation receives plain data (a :class:`SchemeParameters` and a :class:`Particles`) and
knows nothing of TOML, files or the structure. The caller drives it step by step (or with
:meth:`Simulation.advance_to`) and writes outputs between steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from fluid.equations import (
    shifting_diffusivity,
    stable_time_step,
    tait_coefficient,
    update_pressure,
)
from fluid.integrators import Integrator, make_integrator
from fluid.kernels import KERNEL_IDS, SUPPORT_RADIUS_OVER_H, kernel_normalisation, kernel_w
from fluid.neighbours import CellGrid, CellList, cell_reach
from fluid.pairloop import (
    DIFFUSION_IDS,
    NO_SLIP_VELOCITIES,
    VISCOSITY_ARTIFICIAL,
    VISCOSITY_IDS,
    VISCOSITY_SPS,
    WALL_IDS,
    WALLS_ADAMI,
    WALLS_DBC,
    adami_wall_kernel,
    fluid_rates_kernel,
    shepard_probe_kernel,
    sps_stress_kernel,
)
from fluid.particles import BODY, FLUID, INFLOW, OUTFLOW, SPARE, WALL, Particles


@dataclass(frozen=True)
class SchemeParameters:
    """Everything the WCSPH scheme needs, resolved to numbers (SI units)."""

    dp: float
    h: float
    rho0: float
    c0: float
    gamma: float
    gravity: tuple[float, ...]
    kernel: str = "cubic_spline"
    viscosity: str = "artificial"
    alpha: float = 0.02
    nu: float = 1.0e-6
    density_diffusion: str = "fourtakas"
    delta: float = 0.1
    xsph_eps: float = 0.0
    walls: str = "adami"
    no_slip: bool = False
    integrator: str = "symplectic"
    cfl: float = 0.2
    fixed_dt: float = 0.0
    verlet_euler_interval: int = 40
    reorder_interval: int = 20
    max_density_deviation: float = 0.2
    #: the flow speed the case expects (m/s), for the guard's diagnosis; 0 if unknown
    reference_speed: float = 0.0
    #: per axis: True where the domain is periodic (its bounds are then exactly one period)
    periodic: tuple[bool, ...] = ()
    #: a driving acceleration added to gravity in the momentum equation (m/s²), e.g. the body
    #: force of a Poiseuille flow; empty for none
    body_force: tuple[float, ...] = ()
    #: bodies see the no-slip velocity in the viscous term
    body_no_slip: bool = True
    #: particle shifting: "none" or "lind" (Lind et al. 2012)
    shifting: str = "none"
    shifting_coefficient: float = 2.0
    #: no shifting where ∇·r is below this (a free surface); about DIM inside the fluid
    shifting_surface_threshold: float = 1.5
    #: SPS model constants (Dalrymple & Rogers 2006)
    smagorinsky: float = 0.12
    blin: float = 0.0066
    #: uniform pressure added to the EOS (Pa); outputs report P minus it (gauge pressure)
    background_pressure: float = 0.0
    #: some body is two-sided (thinner than twice the kernel support): its wall particles
    #: carry a state per face (:func:`fluid.pairloop.adami_wall_state`); Adami walls only
    two_sided_bodies: bool = False
    #: the no-slip velocity Adami walls and bodies present to the viscous term: "adami"
    #: (2 v_w − ṽ_w) or "linear" (the linear extension through the surface; needs each
    #: boundary particle's frame, :meth:`Simulation.set_wall_frame`)
    no_slip_velocity: str = "adami"
    #: Adami walls and bodies keep the volume dp^dim of their lattice: their mass follows the
    #: extrapolated density (:func:`fluid.pairloop.adami_wall_state`); one-sided bodies only
    constant_wall_volume: bool = False

    @property
    def b_coeff(self) -> float:
        return tait_coefficient(self.c0, self.rho0, self.gamma)


#: the largest time.cfl the schemes here are stable with in practice (the default is 0.2)
MAX_STABLE_CFL = 0.3


#: What to do about fluid found inside the walls (the run.log warning and a failure's cause)
WALL_LEAK_ADVICE = ("raise c0 (fluid.c0, or in a flow case flow.c0_factor, which multiplies the "
                    "current, and fluid.c0_factor, which multiplies sqrt(g·depth) when there is "
                    "gravity), or refine fluid.dp")


class InstabilityError(RuntimeError):
    """The run became unstable. Carries the diagnostic the user needs."""

    def __init__(self, message: str, *, step: int, time: float, particle: int,
                 position: list[float], cause: str) -> None:
        super().__init__(message)
        self.step = step
        self.time = time
        self.particle = particle
        self.position = position
        self.cause = cause

    def diagnostic(self) -> dict:
        return {
            "message": str(self),
            "step": self.step,
            "time_s": self.time,
            "worst_particle": self.particle,
            "worst_particle_position_m": self.position,
            "likely_cause": self.cause,
        }


class RateArrays:
    """The rates of change the pair loop writes, and per-particle diagnostics."""

    NAMES = ("acceleration", "density_rate", "xsph_velocity", "max_mu", "neighbour_count",
             "concentration_gradient", "position_divergence")

    def __init__(self, n: int, dim: int) -> None:
        self.acceleration = np.zeros((n, dim))
        self.density_rate = np.zeros(n)
        self.xsph_velocity = np.zeros((n, dim))
        self.max_mu = np.zeros(n)
        self.neighbour_count = np.zeros(n, dtype=np.int32)
        self.concentration_gradient = np.zeros((n, dim))
        self.position_divergence = np.zeros(n)

    def permute(self, order: np.ndarray) -> None:
        for name in self.NAMES:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))

    def extend(self, extra: int) -> None:
        for name in self.NAMES:
            setattr(self, name, extend_rows(getattr(self, name), extra))

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in self.NAMES}


def extend_rows(arr: np.ndarray, extra: int) -> np.ndarray:
    """``arr`` with ``extra`` rows of zeros appended."""
    tail = np.zeros((extra,) + arr.shape[1:], dtype=arr.dtype)
    return np.ascontiguousarray(np.concatenate([arr, tail]))


@njit(cache=True, parallel=True)
def wrap_periodic(kind, position, lower, period):
    """Bring moving particles back into [lower, lower + period) along periodic axes."""
    n = position.shape[0]
    dim = position.shape[1]
    for i in prange(n):
        k_i = kind[i]
        if k_i != 0 and k_i != 3 and k_i != 4:
            continue
        for k in range(dim):
            if period[k] > 0.0:
                if position[i, k] < lower[k]:
                    position[i, k] += period[k]
                elif position[i, k] >= lower[k] + period[k]:
                    position[i, k] -= period[k]


@njit(cache=True, parallel=True)
def shift_particles(kind, position, velocity, gradient, divergence, coefficient, h, dt,
                    surface_threshold):
    r"""Lind et al. (2012) shifting, :math:`δr_a = -A h |v_a| Δt\, ∇C_a`, of the fluid
    particles whose ∇·r is at least ``surface_threshold`` (none at a free surface).
    Returns the largest |δr|."""
    n = position.shape[0]
    dim = position.shape[1]
    largest = 0.0
    for i in prange(n):
        if kind[i] != 0 or divergence[i] < surface_threshold:
            continue
        v2 = 0.0
        for k in range(dim):
            v2 += velocity[i, k] * velocity[i, k]
        d = shifting_diffusivity(coefficient, h, math.sqrt(v2), dt)
        s2 = 0.0
        for k in range(dim):
            step = -d * gradient[i, k]
            position[i, k] += step
            s2 += step * step
        largest = max(largest, math.sqrt(s2))
    return largest


@njit(cache=True, parallel=True)
def state_check(kind, position, velocity, density, rho0):
    """Per particle: the fluid's |ρ/ρ0 − 1| (inf where the state is not finite), and a flag
    for a non-finite position, velocity or density."""
    n = position.shape[0]
    dim = position.shape[1]
    worst = np.zeros(n)
    bad = np.zeros(n, dtype=np.int8)
    for i in prange(n):
        finite = np.isfinite(density[i])
        for k in range(dim):
            finite = finite and np.isfinite(position[i, k]) and np.isfinite(velocity[i, k])
        if not finite:
            bad[i] = 1
            worst[i] = np.inf
        elif kind[i] == 0:
            worst[i] = abs(density[i] / rho0 - 1.0)
    return worst, bad


@njit(cache=True, parallel=True)
def max_norms(kind, velocity, acceleration):
    """(max fluid speed, max fluid acceleration magnitude)."""
    n = velocity.shape[0]
    dim = velocity.shape[1]
    vmax = 0.0
    amax = 0.0
    for i in prange(n):
        if kind[i] != 0:
            continue
        v2 = 0.0
        a2 = 0.0
        for k in range(dim):
            v2 += velocity[i, k] * velocity[i, k]
            a2 += acceleration[i, k] * acceleration[i, k]
        vmax = max(vmax, math.sqrt(v2))
        amax = max(amax, math.sqrt(a2))
    return vmax, amax


class Simulation:
    """A WCSPH simulation of one particle set in a bounded domain.

    Parameters
    ----------
    particles:
        Fluid and boundary particles.
    scheme:
        The resolved numerical scheme.
    domain_lower, domain_upper:
        The box particles must stay in; leaving it stops the run.
    """

    def __init__(self, particles: Particles, scheme: SchemeParameters,
                 domain_lower: np.ndarray, domain_upper: np.ndarray,
                 open_boundaries=None) -> None:
        self.particles = particles
        self.scheme = scheme
        self.dim = particles.dim
        self.time = 0.0
        self.step_count = 0
        self.last_dt = 0.0
        self.healthy_max_speed = 0.0
        self.evaluations = 0
        self.interactions = 0
        self.largest_shift = 0.0
        support = SUPPORT_RADIUS_OVER_H * scheme.h
        periodic = tuple(scheme.periodic) or (False,) * self.dim
        pad = np.where(np.asarray(periodic), 0.0, 1e-9)
        lower = np.asarray(domain_lower, dtype=float) - pad
        upper = np.asarray(domain_upper, dtype=float) + pad
        self.grid = CellGrid.covering(lower, upper, support, cell_reach(self.dim), periodic)
        self.periodic = periodic
        self.period = self.grid.period
        self.cells = CellList(self.grid, particles.count)
        self.kernel_id = KERNEL_IDS[scheme.kernel]
        self.viscosity_id = VISCOSITY_IDS[scheme.viscosity]
        self.diffusion_id = DIFFUSION_IDS[scheme.density_diffusion]
        self.wall_id = WALL_IDS[scheme.walls]
        self.shifting_on = scheme.shifting != "none"
        self.alpha_d = kernel_normalisation(self.kernel_id, scheme.h, self.dim)
        self.w_dp = kernel_w(self.kernel_id, scheme.dp / scheme.h, self.alpha_d)
        self.two_sided = scheme.two_sided_bodies
        if self.two_sided and self.wall_id != WALLS_ADAMI:
            raise ValueError("two-sided bodies need Adami walls (walls = 'adami'), got "
                             f"walls = '{scheme.walls}'")
        self._fluid_rates = fluid_rates_kernel(
            self.dim, self.kernel_id, self.viscosity_id, self.diffusion_id, scheme.xsph_eps > 0.0,
            self.wall_id == WALLS_DBC, self.shifting_on, periodic, self.two_sided,
        )
        if scheme.no_slip_velocity not in NO_SLIP_VELOCITIES:
            raise ValueError(f"no_slip_velocity must be one of {NO_SLIP_VELOCITIES}, got "
                             f"{scheme.no_slip_velocity!r}")
        self.linear_no_slip = scheme.no_slip_velocity == "linear"
        if scheme.constant_wall_volume and (self.wall_id == WALLS_DBC or self.two_sided):
            raise ValueError("constant_wall_volume needs Adami walls and one-sided bodies")
        #: the boundary particles' fixed volume, or 0 where their mass is fixed instead
        self.wall_volume = scheme.dp**self.dim if scheme.constant_wall_volume else 0.0
        self._adami_wall_state = adami_wall_kernel(self.dim, self.kernel_id, periodic,
                                                   self.two_sided, self.linear_no_slip)
        self._sps_stress = (sps_stress_kernel(self.dim, self.kernel_id, periodic)
                            if self.viscosity_id == VISCOSITY_SPS else None)
        self._shepard_probe = shepard_probe_kernel(self.kernel_id)
        self.gravity = np.zeros(self.dim)
        self.gravity[:] = scheme.gravity
        self.body_acceleration = self.gravity.copy()
        if scheme.body_force:
            self.body_acceleration += np.asarray(scheme.body_force, dtype=float)
        self.integrator: Integrator = make_integrator(
            scheme.integrator, scheme.xsph_eps, scheme.verlet_euler_interval
        )
        n = particles.count
        self.rates = RateArrays(n, self.dim)
        self.sound = np.zeros(n)
        self.velocity_viscous = np.zeros_like(particles.velocity)
        self.wall_acceleration = np.zeros_like(particles.velocity)
        self._allocate_sps(n)
        self._allocate_two_sided(n)
        self._allocate_wall_frame(n)
        self.initial_fluid_mass = float(np.sum(particles.mass[particles.kind == FLUID]))
        #: per body: surface particle identities, normals and areas (set by the builder)
        self.body_surfaces: list[dict[str, np.ndarray]] = []
        #: the walls' inner faces as (axis, coordinate, side, below): side +1 where the wall
        #: lies beyond the coordinate and −1 where it lies below it, and the face counts only
        #: for particles lower than ``below`` (a tank's side walls end at its top; set by the
        #: builder)
        self.wall_faces: list[tuple[int, float, int, float]] = []
        self.open_boundaries = open_boundaries
        if open_boundaries is not None:
            open_boundaries.attach(self)
        self._started = False
        self._index_lists()

    #: per-particle arrays of two-sided bodies (one row each when no body is two-sided)
    TWO_SIDED_ARRAYS = ("side_normal", "side_offset", "back_pressure", "back_density",
                        "back_velocity_viscous")

    def _allocate_two_sided(self, n: int) -> None:
        rows = n if self.two_sided else 1
        #: two-sided body particles: fluid at x is on w's side where
        #: side_normal_w·(x − x_w) + side_offset_w ≥ 0; a zero normal is one-sided
        self.side_normal = np.zeros((rows, self.dim))
        self.side_offset = np.zeros(rows)
        #: the wall state extrapolated from the fluid behind that face
        self.back_pressure = np.zeros(rows)
        self.back_density = np.full(rows, self.scheme.rho0)
        self.back_velocity_viscous = np.zeros((rows, self.dim))
        self._two_sided_members = np.zeros(0, dtype=np.int64)

    #: per-particle arrays of the linear no-slip velocity (one row each without it)
    WALL_FRAME_ARRAYS = ("wall_normal", "wall_depth")
    #: what a checkpoint without an optional array lacked
    OPTIONAL_ARRAY_SOURCES = {
        **dict.fromkeys(TWO_SIDED_ARRAYS, "this run has a two-sided body "
                        "(bodies.<name>.two_sided = true)"),
        **dict.fromkeys(WALL_FRAME_ARRAYS, "this run has walls.no_slip_velocity = 'linear', "
                        "the checkpoint Adami's no-slip velocity"),
    }

    def _optional_arrays(self) -> tuple[str, ...]:
        """The per-particle arrays of the optional models this run has switched on."""
        return ((self.TWO_SIDED_ARRAYS if self.two_sided else ())
                + (self.WALL_FRAME_ARRAYS if self.linear_no_slip else ()))

    def _allocate_wall_frame(self, n: int) -> None:
        rows = n if self.linear_no_slip else 1
        #: boundary particles: the unit normal into the fluid and the depth below the wall
        #: surface (m); depth 0 keeps Adami's no-slip velocity
        self.wall_normal = np.zeros((rows, self.dim))
        self.wall_depth = np.zeros(rows)

    def set_wall_frame(self, normal: np.ndarray, depth: np.ndarray) -> None:
        """The frame of every particle, in the current order, for the linear no-slip velocity
        (:func:`fluid.pairloop.adami_wall_state`): the unit normal from the particle towards
        the fluid and its depth below the wall surface. Only boundary particles' rows are
        read; a depth of 0 keeps Adami's velocity there. Like the two-sided split it keeps
        the built orientation when a body moves."""
        if not self.linear_no_slip:
            raise ValueError("set_wall_frame needs SchemeParameters(no_slip_velocity='linear')")
        normal = np.asarray(normal, dtype=float)
        depth = np.asarray(depth, dtype=float)
        n = self.particles.count
        if normal.shape != (n, self.dim) or depth.shape != (n,):
            raise ValueError(f"the wall frame must have shapes {(n, self.dim)} and {(n,)}, got "
                             f"{normal.shape} and {depth.shape}")
        if np.any(depth < 0.0) or not np.all(np.isfinite(depth)):
            raise ValueError("wall depths must be finite and non-negative")
        length = np.linalg.norm(normal, axis=1)
        framed = depth > 0.0
        if np.any(np.abs(length[framed] - 1.0) > 1e-9):
            raise ValueError("the wall normal of every particle with a depth must be a unit "
                             "vector")
        self.wall_normal = np.ascontiguousarray(normal)
        self.wall_depth = np.ascontiguousarray(depth)

    def set_two_sided(self, body_id: int, normals: np.ndarray, offsets: np.ndarray) -> None:
        """Make one body two-sided. Per particle, in :meth:`body_members` order: the fluid at
        x is on particle w's own side where normals_w·(x − x_w) + offsets_w ≥ 0
        (:attr:`fluid.bodies.BodyParticles.side_normal`). The split moves with each particle
        but keeps its built orientation: a body that turns by θ (a bending bar's slope) tilts
        it by θ against the body, which the small deflections of linear elasticity allow."""
        if not self.two_sided:
            raise ValueError("set_two_sided needs SchemeParameters(two_sided_bodies=True)")
        members = self.body_members(body_id)
        normals = np.asarray(normals, dtype=float)
        offsets = np.asarray(offsets, dtype=float)
        if normals.shape != (members.shape[0], self.dim) or offsets.shape != members.shape:
            raise ValueError(f"the side normals and offsets of body {body_id} must have shapes "
                             f"{(members.shape[0], self.dim)} and {members.shape}, got "
                             f"{normals.shape} and {offsets.shape}")
        self.side_normal[members] = normals
        self.side_offset[members] = offsets
        self._index_lists()

    def _allocate_sps(self, n: int) -> None:
        sps = self.viscosity_id == VISCOSITY_SPS
        self.sps_tau = np.zeros((n if sps else 1, 6))
        self.eddy_viscosity = np.zeros(n if sps else 1)

    def _index_lists(self) -> None:
        """Which particles the pair loops compute: the fluid (and the boundary with DBC walls),
        the boundary for the Adami extrapolation, and the members of each body."""
        kind = self.particles.kind
        boundary = (kind == WALL) | (kind == BODY)
        if self.wall_id == WALLS_DBC:
            self._active = np.flatnonzero((kind == FLUID) | boundary).astype(np.int64)
        else:
            self._active = np.flatnonzero(kind == FLUID).astype(np.int64)
        self._fluid = np.flatnonzero(kind == FLUID).astype(np.int64)
        self._boundary = np.flatnonzero(boundary).astype(np.int64)
        self._buffer = np.flatnonzero((kind == INFLOW) | (kind == OUTFLOW)).astype(np.int64)
        self._density_floor = np.where(kind == FLUID, 0.0, self.scheme.rho0)
        self._no_slip = np.where(kind == BODY, self.scheme.body_no_slip,
                                 self.scheme.no_slip).astype(np.int8)
        if self.two_sided:
            has_normal = np.any(self.side_normal != 0.0, axis=1)
            self._two_sided_members = np.flatnonzero(has_normal & (kind == BODY)).astype(
                np.int64)

    def body_members(self, body_id: int) -> np.ndarray:
        """Indices of the particles of one body, in identity order (stable across reorders)."""
        p = self.particles
        members = np.flatnonzero((p.kind == BODY) & (p.body_id == body_id))
        return members[np.argsort(p.ident[members], kind="stable")].astype(np.int64)

    def set_body_motion(self, body_id: int, position: np.ndarray, velocity: np.ndarray,
                        acceleration: np.ndarray) -> None:
        """Prescribe where one body's particles are and how they move.

        ``position`` is (n, dim) in :meth:`body_members` order; ``velocity`` and
        ``acceleration`` are (n, dim) or (dim,) for a rigid translation. The velocity enters the
        no-slip wall condition and the acceleration the Adami wall pressure, p_w = Σ p_f W +
        (g − a_w)·Σ ρ_f r_wf W, at the next rate evaluation.
        """
        members = self.body_members(body_id)
        self.particles.position[members] = position
        self.particles.velocity[members] = velocity
        self.wall_acceleration[members] = acceleration

    # The integrators see the Simulation as their state.
    @property
    def position(self) -> np.ndarray:
        return self.particles.position

    @property
    def velocity(self) -> np.ndarray:
        return self.particles.velocity

    @property
    def density(self) -> np.ndarray:
        return self.particles.density

    @property
    def kind(self) -> np.ndarray:
        return self.particles.kind

    # ------------------------------------------------------------------ rates
    def evaluate(self, _state: object = None) -> None:
        """Neighbour search, open boundaries, walls, equation of state, SPS stress and the pair
        loop at the current state."""
        p = self.particles
        s = self.scheme
        outside = self.cells.build(p.position, p.kind, SPARE)
        if outside >= 0:
            self._raise_outside(outside)
        n = p.count
        cell_index, order, cell_start = self.cells.arrays(n)
        nx, ny, nz = self.grid.shape
        if self.wall_id == WALLS_DBC:
            # DBC boundary densities never fall below ρ0 (Crespo et al. 2007), so walls
            # do not pull fluid with a negative pressure.
            np.maximum(p.density, self._density_floor, out=p.density)
        if self.open_boundaries is not None:
            self.open_boundaries.extrapolate(self, order, cell_start)
        update_pressure(p.density, p.kind, p.pressure, self.sound, s.rho0, s.b_coeff, s.gamma,
                        s.c0, s.background_pressure)
        if self.wall_id == WALLS_ADAMI:
            self._adami_wall_state(
                self._boundary, p.position, p.velocity, p.density, p.pressure, p.kind,
                self.wall_acceleration,
                cell_index, order, cell_start, nx, ny, nz, self.period,
                s.h, self.alpha_d, s.rho0, s.b_coeff, s.gamma, self.gravity, self._no_slip,
                self.velocity_viscous, s.background_pressure,
                self.side_normal, self.side_offset, 1, p.pressure, p.density,
                self.wall_normal, self.wall_depth, 0.5 * s.dp, p.mass, self.wall_volume,
            )
            if self.two_sided:
                self._adami_wall_state(
                    self._two_sided_members, p.position, p.velocity, p.density, p.pressure,
                    p.kind, self.wall_acceleration,
                    cell_index, order, cell_start, nx, ny, nz, self.period,
                    s.h, self.alpha_d, s.rho0, s.b_coeff, s.gamma, self.gravity, self._no_slip,
                    self.back_velocity_viscous, s.background_pressure,
                    self.side_normal, self.side_offset, -1, self.back_pressure,
                    self.back_density, self.wall_normal, self.wall_depth, 0.5 * s.dp,
                    p.mass, 0.0,
                )
            velocity_viscous = self.velocity_viscous
        else:
            velocity_viscous = p.velocity
        if self._sps_stress is not None:
            self._sps_stress(
                self._fluid, p.position, p.velocity, velocity_viscous, p.density, p.mass,
                p.kind, cell_index, order, cell_start, nx, ny, nz, self.period,
                s.h, self.alpha_d, s.dp, s.smagorinsky, s.blin, self.sps_tau,
                self.eddy_viscosity,
            )
        r = self.rates
        self._fluid_rates(
            self._active, p.position, p.velocity, velocity_viscous, p.density, p.pressure,
            self.sound, p.mass, p.kind, self.sps_tau,
            cell_index, order, cell_start, nx, ny, nz, self.period,
            s.h, self.alpha_d, s.rho0, s.b_coeff, s.gamma, s.c0, s.alpha, s.nu, s.delta,
            self.gravity, self.body_acceleration, self.w_dp,
            r.acceleration, r.density_rate, r.xsph_velocity, r.max_mu, r.neighbour_count,
            r.concentration_gradient, r.position_divergence,
            self.side_normal, self.side_offset, self.back_pressure, self.back_density,
            self.back_velocity_viscous,
        )
        self.evaluations += 1

    def cell_arrays(self) -> tuple:
        """(cell_index, order, cell_start) of the last neighbour search, and the grid shape."""
        return (*self.cells.arrays(self.particles.count), *self.grid.shape)

    def time_step(self) -> float:
        """Δt from the current rates (or the fixed step)."""
        s = self.scheme
        if s.fixed_dt > 0.0:
            self.healthy_max_speed = self.max_speed()
            return s.fixed_dt
        vmax, amax = max_norms(self.particles.kind, self.particles.velocity,
                               self.rates.acceleration)
        self.healthy_max_speed = float(vmax)
        mu_max = float(np.max(self.rates.max_mu)) if self.particles.count else 0.0
        nu = s.nu
        if self.viscosity_id == VISCOSITY_SPS and self._fluid.size:
            nu += float(np.max(self.eddy_viscosity[self._fluid]))
        return stable_time_step(s.h, s.c0, amax, mu_max, nu, s.cfl,
                                self.viscosity_id != VISCOSITY_ARTIFICIAL)

    # ---------------------------------------------------------------- stepping
    def start(self) -> None:
        """Evaluate the rates at the initial state (once, before the first step)."""
        if not self._started:
            self.evaluate()
            self._started = True

    def step(self) -> float:
        """Advance one time step; returns Δt. Raises InstabilityError when the guard trips."""
        self.start()
        s = self.scheme
        if s.reorder_interval > 0 and self.step_count % s.reorder_interval == 0:
            self.reorder()
        dt = self.time_step()
        if not (dt > 0.0 and math.isfinite(dt)):
            self._raise_unstable(int(np.argmax(self.rates.max_mu)), "non-finite time step")
        count_before = int(np.sum(self.rates.neighbour_count, dtype=np.int64))
        if self.open_boundaries is not None:
            self.open_boundaries.reserve(self)
        self.integrator.step(self, self.evaluate, dt, self._before_final_evaluate)
        self.interactions += count_before * self.integrator.evaluations_per_step
        self.time += dt
        self.step_count += 1
        self.last_dt = dt
        self.check()
        return dt

    def advance_to(self, t_end: float, on_step=None) -> None:
        """Step until the time reaches ``t_end`` (the last step is not shortened, so that a
        run stopped and resumed takes exactly the steps of an uninterrupted one)."""
        self.start()
        while self.time < t_end - 1e-12 * max(1.0, abs(t_end)):
            self.step()
            if on_step is not None:
                on_step(self)

    def _before_final_evaluate(self, dt: float) -> None:
        """Position changes that are not part of the integration, made once per step at
        x^{n+1} just before the rates there are evaluated: buffer motion and open-boundary
        transfers, particle shifting, and the wrap of periodic axes."""
        p = self.particles
        if self.open_boundaries is not None:
            self.open_boundaries.advance(self, self.time + dt, dt)
        if self.shifting_on:
            s = self.scheme
            self.largest_shift = float(shift_particles(
                p.kind, p.position, p.velocity, self.rates.concentration_gradient,
                self.rates.position_divergence, s.shifting_coefficient, s.h, dt,
                s.shifting_surface_threshold,
            ))
        if any(self.periodic):
            wrap_periodic(p.kind, p.position, self.grid.origin[: self.dim],
                          self.period[: self.dim])

    def grow(self, extra: int) -> None:
        """Append ``extra`` spare particle slots to every per-particle array."""
        if extra <= 0:
            return
        like = int(self._fluid[0]) if self._fluid.size else 0
        self.particles.extend(extra, like)
        self.rates.extend(extra)
        self.integrator.extend(extra)
        self.sound = extend_rows(self.sound, extra)
        self.velocity_viscous = extend_rows(self.velocity_viscous, extra)
        self.wall_acceleration = extend_rows(self.wall_acceleration, extra)
        if self.viscosity_id == VISCOSITY_SPS:
            self.sps_tau = extend_rows(self.sps_tau, extra)
            self.eddy_viscosity = extend_rows(self.eddy_viscosity, extra)
        for name in self._optional_arrays():
            setattr(self, name, extend_rows(getattr(self, name), extra))
        self._index_lists()

    def reorder(self) -> None:
        """Sort every per-particle array by cell, for memory locality in the pair loop."""
        self.cells.build(self.particles.position, self.particles.kind, SPARE)
        order = self.cells.order[: self.particles.count].copy()
        self.particles.permute(order)
        self.rates.permute(order)
        self.integrator.permute(order)
        self.sound = np.ascontiguousarray(self.sound[order])
        self.velocity_viscous = np.ascontiguousarray(self.velocity_viscous[order])
        self.wall_acceleration = np.ascontiguousarray(self.wall_acceleration[order])
        if self.viscosity_id == VISCOSITY_SPS:
            self.sps_tau = np.ascontiguousarray(self.sps_tau[order])
            self.eddy_viscosity = np.ascontiguousarray(self.eddy_viscosity[order])
        for name in self._optional_arrays():
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))
        self._index_lists()

    # ------------------------------------------------------------------- guard
    def check(self) -> None:
        """The instability guard: NaN, density deviation beyond the bound."""
        p = self.particles
        worst, bad = state_check(p.kind, p.position, p.velocity, p.density, self.scheme.rho0)
        if bad.any():
            i = int(np.argmax(bad))
            self._raise_unstable(i, "non-finite position, velocity or density")
        i = int(np.argmax(worst))
        if worst[i] > self.scheme.max_density_deviation:
            self._raise_unstable(
                i, f"density deviation |ρ/ρ0 − 1| = {worst[i]:.3g} exceeds "
                f"guard.max_density_deviation = {self.scheme.max_density_deviation}"
            )

    def likely_cause(self) -> str:
        """The most likely reason for an instability, from the last healthy step's numbers."""
        s = self.scheme
        courant = self.last_dt * s.c0 / s.h
        # time.cfl above 0.3 fails first through the viscous and force limits, whose Courant
        # number the acoustic one does not show.
        if courant > 0.5 or (s.fixed_dt <= 0.0 and s.cfl > MAX_STABLE_CFL):
            return (f"dt too large for c0: the acoustic Courant number dt·c0/h was "
                    f"{courant:.3g} (last dt = {self.last_dt:.3g} s, h/c0 = {s.h / s.c0:.3g} s; "
                    f"keep it below about 0.4) with time.cfl = {s.cfl:g} (stable up to about "
                    f"{MAX_STABLE_CFL:g}): lower time.cfl or time.dt")
        leaks = []
        entered = self.fluid_inside_bodies()
        if entered:
            body, count = max(entered.items(), key=lambda item: item[1])
            leaks.append(f"{count} fluid particle(s) got inside body {body} (more than dp/2 "
                         "behind its surface particles), so its wall is too thin or too coarse "
                         "for the flow: refine fluid.dp (at least 8 particles across a "
                         "cylinder), add layers to the body, or lower the speed")
        count, deepest = self.fluid_inside_walls()
        if count:
            where = [round(float(x), 6) for x in self.particles.position[deepest]]
            leaks.append(f"{count} fluid particle(s) got into the walls (more than dp/2 beyond "
                         f"a wall's inner face; the deepest, particle "
                         f"{int(self.particles.ident[deepest])}, at {where}), so the walls are "
                         f"too soft for the flow there: {WALL_LEAK_ADVICE}")
        if leaks:
            return "; and ".join(leaks)
        u_max = max(self.healthy_max_speed, s.reference_speed)
        if u_max > 0.1 * s.c0:
            return (f"c0 below 10·U_max (U_max = {u_max:.3g} m/s, the larger of the expected "
                    f"speed and the speed before the failure; c0 = {s.c0:.3g} m/s): raise "
                    "fluid.c0 or fluid.c0_factor")
        return ("too little dissipation or a bad initial state: lower time.cfl, raise "
                "fluid.alpha, enable fluid.density_diffusion, or check the geometry")

    def fluid_inside_bodies(self) -> dict[int, int]:
        """Per body (its body id, the index in :attr:`body_surfaces`), how many fluid particles
        lie more than dp/2 behind the nearest of its surface particles, (x − x_s)·n_s < −dp/2
        with n_s the outward normal: fluid that has leaked through the body's wall. Only
        bodies with leaks are listed. Brute force over the fluid in each body's bounding box;
        it is run only when a run has failed."""
        p = self.particles
        dim, dp = self.dim, self.scheme.dp
        fluid = np.flatnonzero(p.kind == FLUID)
        entered = {}
        for body, surface in enumerate(self.body_surfaces):
            members = self.body_members(body)
            index = members[np.searchsorted(p.ident[members], surface["ident"])]
            xs, normal = p.position[index, :dim], surface["normal"][:, :dim]
            lo, hi = xs.min(axis=0) - dp, xs.max(axis=0) + dp
            near = fluid[np.all((p.position[fluid, :dim] > lo) & (p.position[fluid, :dim] < hi),
                                axis=1)]
            count = 0
            for start in range(0, near.size, 256):
                x = p.position[near[start:start + 256], :dim]
                d2 = np.sum((x[:, None, :] - xs[None, :, :]) ** 2, axis=2)
                nearest = np.argmin(d2, axis=1)
                depth = np.sum((x - xs[nearest]) * normal[nearest], axis=1)
                count += int(np.count_nonzero(depth < -0.5 * dp))
            if count:
                entered[body] = count
        return entered

    def fluid_inside_walls(self) -> tuple[int, int]:
        """How many fluid particles lie more than dp/2 beyond the inner face of a wall (the
        criterion of :meth:`fluid_inside_bodies`), and the index of the deepest (−1 if none).
        Only the faces in :attr:`wall_faces` count; a tank's box obstacles do not."""
        p = self.particles
        fluid = np.flatnonzero(p.kind == FLUID)
        depth = np.zeros(fluid.size)
        vertical = p.position[fluid, self.dim - 1]
        for axis, coordinate, side, below in self.wall_faces:
            into = np.where(vertical < below, side * (p.position[fluid, axis] - coordinate),
                            -np.inf)
            depth = np.fmax(depth, into)  # fmax: a non-finite position does not count
        beyond = depth > 0.5 * self.scheme.dp
        if not beyond.any():
            return 0, -1
        return int(np.count_nonzero(beyond)), int(fluid[np.argmax(depth)])

    def _raise_unstable(self, index: int, what: str) -> None:
        p = self.particles
        pos = [float(x) for x in p.position[index]]
        cause = self.likely_cause()
        raise InstabilityError(
            f"Unstable at step {self.step_count}, t = {self.time:.6g} s: {what}; worst particle "
            f"{int(p.ident[index])} at {pos}. Likely cause: {cause}.",
            step=self.step_count, time=self.time, particle=int(p.ident[index]), position=pos,
            cause=cause,
        )

    def _raise_outside(self, index: int) -> None:
        p = self.particles
        pos = [float(x) for x in p.position[index]]
        cause = self.likely_cause()
        raise InstabilityError(
            f"Particle {int(p.ident[index])} left the domain at step {self.step_count}, "
            f"t = {self.time:.6g} s, at {pos} (domain {list(self.grid.origin[: self.dim])} to "
            f"{list(self.grid.upper[: self.dim])}). Likely cause: {cause}.",
            step=self.step_count, time=self.time, particle=int(p.ident[index]), position=pos,
            cause=cause,
        )

    # ------------------------------------------------------------ diagnostics
    def energies(self) -> tuple[float, float]:
        """(kinetic, potential) energy of the fluid, J (per metre in 2D)."""
        p = self.particles
        fluid = p.kind == FLUID
        m = p.mass[fluid]
        kinetic = 0.5 * float(np.sum(m * np.sum(p.velocity[fluid] ** 2, axis=1)))
        potential = -float(np.sum(m * (p.position[fluid] @ self.gravity)))
        return kinetic, potential

    def probe_pressure(self, probes: np.ndarray) -> np.ndarray:
        p = self.particles
        if probes.size == 0:
            return np.zeros(0)
        s = self.scheme
        update_pressure(p.density, p.kind, p.pressure, self.sound, s.rho0, s.b_coeff, s.gamma,
                        s.c0, s.background_pressure)
        return self._shepard_probe(np.ascontiguousarray(probes, dtype=float), p.position,
                                   p.pressure, p.mass, p.density, p.kind, s.h,
                                   self.alpha_d) - s.background_pressure

    def gauge_pressure(self) -> np.ndarray:
        """Every particle's pressure less the background pressure (Pa)."""
        return self.particles.pressure - self.scheme.background_pressure

    def max_speed(self) -> float:
        vmax, _ = max_norms(self.particles.kind, self.particles.velocity, self.rates.acceleration)
        return float(vmax)

    # ------------------------------------------------------------ checkpoints
    def checkpoint_state(self) -> tuple[dict, dict, dict]:
        """(particle arrays, attributes, integrator and rate arrays) for a checkpoint."""
        extra = {f"rates_{k}": v for k, v in self.rates.arrays().items()}
        extra.update({f"history_{k}": v for k, v in self.integrator.history().items()})
        extra["sound"] = self.sound
        extra["velocity_viscous"] = self.velocity_viscous
        extra["wall_acceleration"] = self.wall_acceleration
        attrs = {"time": self.time, "step": self.step_count, "last_dt": self.last_dt,
                 "evaluations": self.evaluations, "interactions": self.interactions,
                 "integrator": self.integrator.name}
        if self.viscosity_id == VISCOSITY_SPS:
            extra["sps_tau"] = self.sps_tau
            extra["eddy_viscosity"] = self.eddy_viscosity
        extra.update({name: getattr(self, name) for name in self._optional_arrays()})
        if self.open_boundaries is not None:
            attrs.update(self.open_boundaries.checkpoint_attrs())
        return self.particles.arrays(), attrs, extra

    def restore_state(self, arrays: dict, attrs: dict, extra: dict) -> None:
        """Continue from a checkpoint written by :meth:`checkpoint_state`."""
        if attrs.get("integrator") != self.integrator.name:
            raise ValueError(
                f"the checkpoint was written by the '{attrs.get('integrator')}' integrator; this "
                f"run uses '{self.integrator.name}'"
            )
        self.particles = Particles(**{k: arrays[k] for k in Particles.ARRAY_NAMES})
        n = self.particles.count
        self.rates = RateArrays(n, self.dim)
        for name in RateArrays.NAMES:
            setattr(self.rates, name, np.array(extra[f"rates_{name}"]))
        self.integrator.restore(
            {k[len("history_"):]: v for k, v in extra.items() if k.startswith("history_")}
        )
        self.sound = np.array(extra["sound"])
        self.velocity_viscous = np.array(extra["velocity_viscous"])
        self.wall_acceleration = (np.array(extra["wall_acceleration"])
                                  if "wall_acceleration" in extra
                                  else np.zeros_like(self.particles.velocity))
        self._allocate_sps(n)
        if "sps_tau" in extra:
            self.sps_tau = np.array(extra["sps_tau"])
            self.eddy_viscosity = np.array(extra["eddy_viscosity"])
        self._allocate_two_sided(n)
        self._allocate_wall_frame(n)
        missing = [name for name in self._optional_arrays() if name not in extra]
        if missing:
            raise ValueError(f"the checkpoint was written without {missing[0]}: "
                             f"{self.OPTIONAL_ARRAY_SOURCES[missing[0]]}: start it afresh")
        for name in self._optional_arrays():
            setattr(self, name, np.array(extra[name]))
        if self.open_boundaries is not None:
            self.open_boundaries.restore_attrs(attrs)
        self.cells = CellList(self.grid, n)
        self.time = float(attrs["time"])
        self.step_count = int(attrs["step"])
        self.last_dt = float(attrs["last_dt"])
        self.evaluations = int(attrs["evaluations"])
        self.interactions = int(attrs["interactions"])
        self._started = True
        self._index_lists()
