"""Rigid bodies made of boundary particles: circular cylinders in 2D and vertical ones in 3D.

The fluid occupies r > R outside a cylinder of radius R. As with the tank walls in
:mod:`fluid.geometry`, the body's particles sit *inside* the body, in rings at

    r_k = R − (k + ½) dp,   k = 0 … layers − 1,

so the physical surface r = R lies dp/2 outside the first ring, halfway between the body's
outermost particles and the nearest fluid particles. That is where the Adami, Hu & Adams (2012,
J. Comput. Phys. 231, 7057–7075) wall boundary puts the wall when it extrapolates pressure and
velocity from the fluid onto the boundary particles. Enough layers must be used to fill the
kernel support (2h for the kernels here) measured inwards from the surface.

Numpy only: these arrays are built once, at set-up, and handed to the Numba solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass
class BodyParticles:
    """Boundary particles of one rigid body.

    position: (N, dim) coordinates.
    normal:   (N, dim) outward unit normals (radial for cylinders, horizontal in 3D).
    area:     (N,) surface measure carried by each particle: length (2D) or area (3D) of the
              surface r = R it stands for on the outermost ring, 0 on the inner rings, so that
              Σ area is the body's surface and Σ p·n·area approximates the pressure force.
    surface:  (N,) True on the outermost ring.
    layer:    (N,) ring index k, 0 on the outermost ring.
    """

    position: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    surface: np.ndarray
    layer: np.ndarray

    def __len__(self) -> int:
        return int(self.position.shape[0])


def _check(radius: float, dp: float, layers: int) -> None:
    if not dp > 0.0:
        raise ValueError(f"dp must be positive, got {dp}")
    if not radius > 0.5 * dp:
        raise ValueError(f"radius must exceed dp/2 so that the outer ring exists, got "
                         f"radius={radius}, dp={dp}")
    if layers < 1:
        raise ValueError(f"layers must be at least 1, got {layers}")


def cylinder_rings_2d(center: ArrayLike, radius: float, dp: float, layers: int) -> BodyParticles:
    """Staggered concentric rings of particles filling a circular cylinder's boundary layer.

    Ring k has radius r_k = R − (k + ½) dp and n_k = max(1, round(2π r_k / dp)) particles at
    angles θ_kj = φ_k + 2π j / n_k, with φ_0 = 0 and φ_k = φ_{k−1} + π / n_k: each ring is
    turned by half its own spacing relative to the previous one, so that particles of
    neighbouring rings interleave rather than line up radially (a line-up leaves radial gaps
    through which fluid particles can leak).

    The arc spacing on ring k is 2π r_k / n_k, which differs from dp by at most 1/(2 n_k)
    relative; rings close to the axis, with few particles, are therefore coarser.

    Rings with r_k ≤ 0 are skipped and no particle is placed at the centre, so the innermost
    ring lies within dp of the axis. A centre particle would matter only if the axis were within
    the kernel support 2h of the fluid, i.e. R + dp/2 < 2h; a cylinder that thin spans a few dp
    and is under-resolved whatever is done at its axis.

    Outer-ring particles carry area 2πR/n_0 each (length of the surface r = R per particle,
    not of the ring r_0), so the areas add up to the true perimeter 2πR.
    """
    _check(radius, dp, layers)
    center = np.asarray(center, dtype=float).reshape(2)
    positions, normals, areas, rings = [], [], [], []
    phase = 0.0
    n_outer = 0
    for k in range(layers):
        r_k = radius - (k + 0.5) * dp
        if r_k <= 0.0:
            break
        n_k = max(1, int(round(2.0 * np.pi * r_k / dp)))
        if k == 0:
            n_outer = n_k
        else:
            phase += np.pi / n_k
        theta = phase + 2.0 * np.pi * np.arange(n_k) / n_k
        radial = np.stack([np.cos(theta), np.sin(theta)], axis=1)
        positions.append(center + r_k * radial)
        normals.append(radial)
        areas.append(np.full(n_k, 2.0 * np.pi * radius / n_outer if k == 0 else 0.0))
        rings.append(np.full(n_k, k, dtype=np.int64))
    layer = np.concatenate(rings)
    return BodyParticles(
        position=np.concatenate(positions),
        normal=np.concatenate(normals),
        area=np.concatenate(areas),
        surface=layer == 0,
        layer=layer,
    )


def vertical_cylinder_3d(center_xy: ArrayLike, radius: float, dp: float, layers: int,
                         z_levels: ArrayLike) -> BodyParticles:
    """A vertical (z-axis) cylinder: the 2D rings of :func:`cylinder_rings_2d` at each z level.

    Normals are horizontal and radial, (n_x, n_y, 0). Each outer-ring particle stands for a
    patch of the lateral surface of arc length 2πR/n_0 and height dp, so its area is
    (2πR/n_0)·dp and the total is 2πR·dp·len(z_levels): the lateral area of the cylinder
    between the levels when they are dp apart. Ends (top and bottom caps) are not built here.
    """
    z_levels = np.asarray(z_levels, dtype=float).ravel()
    if z_levels.size == 0:
        raise ValueError("z_levels must hold at least one level")
    ring = cylinder_rings_2d(center_xy, radius, dp, layers)
    n_ring, n_z = len(ring), z_levels.size
    position = np.empty((n_z * n_ring, 3))
    position[:, :2] = np.tile(ring.position, (n_z, 1))
    position[:, 2] = np.repeat(z_levels, n_ring)
    normal = np.zeros((n_z * n_ring, 3))
    normal[:, :2] = np.tile(ring.normal, (n_z, 1))
    return BodyParticles(
        position=position,
        normal=normal,
        area=np.tile(ring.area * dp, n_z),
        surface=np.tile(ring.surface, n_z),
        layer=np.tile(ring.layer, n_z),
    )


def inside_cylinder(points: ArrayLike, center: ArrayLike, radius: float,
                    clearance: float = 0.0) -> np.ndarray:
    """Mask of points whose distance to the cylinder's axis is < radius + clearance.

    ``points`` is (N, 2) or (N, 3); in 3D only x and y count (the axis is vertical). A positive
    clearance also catches points just outside the surface, e.g. to remove fluid particles
    closer than dp/2 to the body when it is inserted into a lattice.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"points must be (N, 2) or (N, 3), got shape {points.shape}")
    center = np.asarray(center, dtype=float).ravel()[:2]
    distance = np.hypot(points[:, 0] - center[0], points[:, 1] - center[1])
    return distance < radius + clearance


def body_surface_area(body: BodyParticles) -> float:
    """Σ area over the body's particles: the perimeter (2D) or lateral area (3D) it represents."""
    return float(np.sum(body.area))


def ramped_oscillation(t: float, amplitude: ArrayLike, period: float,
                       ramp_time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Displacement, velocity and acceleration of a prescribed oscillation that starts at rest.

    .. math::
        d(t) = A\, r(t) \sin\omega t, \qquad
        r(t) = \tfrac12 \big(1 - \cos(\pi t / T_r)\big) \ (t < T_r), \quad 1 \ (t \ge T_r),

    with ω = 2π/T. The (1 − cos)/2 envelope makes d, v and a continuous at t = 0 (an impulsive
    start would send a pressure wave through the weakly compressible fluid). v and a are the
    exact time derivatives, r' and r'' included.
    """
    amplitude = np.asarray(amplitude, dtype=float)
    omega = 2.0 * np.pi / period
    if ramp_time > 0.0 and t < ramp_time:
        k = np.pi / ramp_time
        r = 0.5 * (1.0 - np.cos(k * t))
        dr, ddr = 0.5 * k * np.sin(k * t), 0.5 * k * k * np.cos(k * t)
    else:
        r, dr, ddr = 1.0, 0.0, 0.0
    s, c = np.sin(omega * t), np.cos(omega * t)
    displacement = amplitude * r * s
    velocity = amplitude * (dr * s + r * omega * c)
    acceleration = amplitude * (ddr * s + 2.0 * dr * omega * c - r * omega * omega * s)
    return displacement, velocity, acceleration
