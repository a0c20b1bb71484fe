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
        sim = self.sim
        p = sim.particles
        s = sim.scheme
        members = sim.body_members(body_id)
        pressure = np.zeros((members.shape[0], sim.dim))
        viscous = np.zeros_like(pressure)
        cell_index, order, cell_start, nx, ny, nz = sim.cell_arrays()
        velocity_viscous = sim.velocity_viscous if sim.wall_id == WALLS_ADAMI else p.velocity
        self._kernel(members, p.position, p.velocity, velocity_viscous, p.density, p.pressure,
                     sim.sound, p.mass, p.kind, sim.sps_tau, cell_index, order, cell_start,
                     nx, ny, nz, sim.period, s.h, sim.alpha_d, s.alpha, s.nu,
                     s.background_pressure, pressure, viscous,
                     sim.side_normal, sim.side_offset, sim.back_pressure, sim.back_density,
                     sim.back_velocity_viscous)
        return members, pressure, viscous

    def load(self, body_id: int) -> BodyLoad:
        return self.load_from(body_id, *self.particle_forces(body_id))

    def load_from(self, body_id: int, members: np.ndarray, pressure: np.ndarray,
                  viscous: np.ndarray) -> BodyLoad:
        """The body's load from its per-particle forces (see :meth:`particle_forces`)."""
        points = self.sim.particles.position[members]
        moment = moment_about(points, pressure + viscous, self.moment_points[body_id])
        return BodyLoad(pressure.sum(axis=0), viscous.sum(axis=0), moment)
