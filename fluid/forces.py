"""Forces and moments of the fluid on rigid bodies.

:class:`BodyForces` evaluates :func:`fluid.pairloop.body_forces` for the particles of every body
and sums them: the force on a body is exactly minus the momentum the fluid gained from it in the
pair loop (Newton's third law), split into its pressure and viscous parts, and the moment is
M = Σ_w (x_w − x_0) × F_w about a point the case gives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fluid.pairloop import WALLS_ADAMI, body_forces_kernel


@dataclass
class BodyLoad:
    """The load on one body at one instant (SI units; per metre in 2D)."""

    pressure_force: np.ndarray
    viscous_force: np.ndarray
    #: (1,) in 2D (about z), (3,) in 3D
    moment: np.ndarray

    @property
    def force(self) -> np.ndarray:
        return self.pressure_force + self.viscous_force


def moment_about(points: np.ndarray, forces: np.ndarray, origin: np.ndarray) -> np.ndarray:
    r"""Σ (x − x_0) × F: the scalar z-moment in 2D (returned as a (1,) array), a vector in 3D."""
    arm = points - origin
    if points.shape[1] == 2:
        return np.array([np.sum(arm[:, 0] * forces[:, 1] - arm[:, 1] * forces[:, 0])])
    return np.sum(np.cross(arm, forces), axis=0)


class BodyForces:
    """Per-particle and per-body fluid forces on the bodies of a Simulation."""

    def __init__(self, sim, moment_points: list[np.ndarray]) -> None:
        self.sim = sim
        self.moment_points = [np.asarray(m, dtype=float) for m in moment_points]
        self._kernel = body_forces_kernel(sim.dim, sim.kernel_id, sim.viscosity_id,
                                          sim.periodic, sim.two_sided)

    def particle_forces(self, body_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(members, pressure force, viscous force) of one body's particles, at the state of
        the last rate evaluation; members in identity order."""
        members = self.sim.body_members(body_id)
        pressure, viscous = self._evaluate(members, self.sim.scheme.background_pressure)
        return members, pressure, viscous

    def background_force(self, body_id: int,
                         gauge_pressure_force: np.ndarray | None = None) -> np.ndarray:
        """The part of the force between the fluid and one body that the background pressure
        P_b makes, summed over the body's particles: the pressure force with full pressures
        P minus the one with gauge pressures P − P_b (:func:`fluid.pairloop.body_forces`).

        A uniform pressure exerts no net force on a closed body, but its discrete pair sum
        does not vanish where the fluid's particles sit unevenly around the body; the fluid
        feels full pressures in :func:`fluid.pairloop.fluid_rates`, so this part is in the
        momentum it exchanges with the body, though not in the reported gauge force. Measured
        on the DFG 2D-1 runs (P_b = 200 Pa, five ρŪ²): +0.21 and +0.22 in cD at D/20 and D/10;
        the momentum balance of the flow on boxes around the body
        (:mod:`coupling.momentum_balance`) lies nearer the gauge force plus it than the gauge
        force alone.

        ``gauge_pressure_force``: the body's per-particle gauge pressure forces at this state
        (from :meth:`particle_forces`), when the caller has them, so they are not evaluated
        twice."""
        sim = self.sim
        if sim.scheme.background_pressure == 0.0:
            return np.zeros(sim.dim)
        members = sim.body_members(body_id)
        gauge = (self._evaluate(members, sim.scheme.background_pressure)[0]
                 if gauge_pressure_force is None else gauge_pressure_force)
        full, _ = self._evaluate(members, 0.0)
        return (full - gauge).sum(axis=0)

    def _evaluate(self, members: np.ndarray, p_background: float
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Per-particle (pressure, viscous) forces, pressures taken relative to
        ``p_background``."""
        sim = self.sim
        p = sim.particles
        s = sim.scheme
        pressure = np.zeros((members.shape[0], sim.dim))
        viscous = np.zeros_like(pressure)
        cell_index, order, cell_start, nx, ny, nz = sim.cell_arrays()
        velocity_viscous = sim.velocity_viscous if sim.wall_id == WALLS_ADAMI else p.velocity
        self._kernel(members, p.position, p.velocity, velocity_viscous, p.density, p.pressure,
                     sim.sound, p.mass, p.kind, sim.sps_tau, cell_index, order, cell_start,
                     nx, ny, nz, sim.period, s.h, sim.alpha_d, s.alpha, s.nu,
                     p_background, pressure, viscous,
                     sim.side_normal, sim.side_offset, sim.back_pressure, sim.back_density,
                     sim.back_velocity_viscous)
        return pressure, viscous

    def load(self, body_id: int) -> BodyLoad:
        return self.load_from(body_id, *self.particle_forces(body_id))

    def load_from(self, body_id: int, members: np.ndarray, pressure: np.ndarray,
                  viscous: np.ndarray) -> BodyLoad:
        """The body's load from its per-particle forces (see :meth:`particle_forces`)."""
        points = self.sim.particles.position[members]
        moment = moment_about(points, pressure + viscous, self.moment_points[body_id])
        return BodyLoad(pressure.sum(axis=0), viscous.sum(axis=0), moment)
