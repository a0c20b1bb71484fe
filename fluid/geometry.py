"""Geometry builders: particle lattices for water blocks, tanks and solid obstacles.

All lattices share one grid: points sit at ``dp/2 + k·dp`` from the tank's inner walls, so a wall
surface lies halfway between the last fluid particle and the first wall particle (as the Adami
wall boundary assumes), and wall particles continue the lattice outwards.
"""

from __future__ import annotations

import numpy as np

from fluid.equations import hydrostatic_density, tait_coefficient
from fluid.particles import FLUID, WALL, Particles


def lattice(lower: np.ndarray, upper: np.ndarray, dp: float) -> np.ndarray:
    """Points ``lower + dp/2 + k·dp`` that lie inside the box [lower, upper] (N, dim)."""
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    axes = []
    for lo, hi in zip(lower, upper, strict=True):
        count = int(np.floor((hi - lo) / dp + 1e-9))
        axes.append(lo + dp * (0.5 + np.arange(count)))
    mesh = np.meshgrid(*axes, indexing="ij")
    # x varies fastest so that the initial order is close to the cell order.
    return np.stack([m.transpose().ravel() for m in mesh], axis=1)


def inside_boxes(points: np.ndarray, boxes: list[np.ndarray]) -> np.ndarray:
    """Mask of the points that lie inside any of the boxes (each [lower..., upper...])."""
    dim = points.shape[1]
    mask = np.zeros(points.shape[0], dtype=bool)
    for box in boxes:
        box = np.asarray(box, dtype=float)
        mask |= np.all((points >= box[:dim]) & (points <= box[dim:]), axis=1)
    return mask


def tank_wall_points(tank_size: np.ndarray, dp: float, layers: int) -> np.ndarray:
    """Wall particles of an open-topped tank [0, tank_size]: ``layers`` lattice layers outside
    the floor and the side walls, up to the tank top."""
    tank_size = np.asarray(tank_size, dtype=float)
    dim = tank_size.shape[0]
    lower = -layers * dp * np.ones(dim)
    upper = tank_size + layers * dp
    upper[-1] = tank_size[-1]
    # Snap the outer box onto the inner lattice so that wall layers continue it.
    counts = np.floor(tank_size / dp + 1e-9)
    inner_upper = counts * dp
    upper[:-1] = inner_upper[:-1] + layers * dp
    points = lattice(lower, upper, dp)
    horizontal = points[:, :-1]
    inner = (
        np.all(horizontal > 0.0, axis=1)
        & np.all(horizontal < inner_upper[:-1], axis=1)
        & (points[:, -1] > 0.0)
    )
    return points[~inner]


def obstacle_points(box: np.ndarray, dp: float, dim: int) -> np.ndarray:
    """A solid obstacle box filled with wall particles on the tank lattice."""
    box = np.asarray(box, dtype=float)
    lower = np.floor(box[:dim] / dp + 1e-9) * dp
    upper = np.ceil(box[dim:] / dp - 1e-9) * dp
    return lattice(lower, upper, dp)


def build_tank(
    tank_size: np.ndarray,
    water_origin: np.ndarray,
    water_size: np.ndarray,
    dp: float,
    rho0: float,
    c0: float,
    gravity: float,
    layers: int,
    obstacles: list[np.ndarray] | None = None,
    gamma: float = 7.0,
) -> Particles:
    """A tank with a block of water at hydrostatic rest and optional solid obstacles.

    Fluid mass is ρ0·dp^dim. Fluid (and wall) densities start hydrostatic below the water
    surface, ρ = ρ0 (1 + ρ0 g d / B)^{1/γ}, so the column starts near equilibrium.
    """
    tank_size = np.asarray(tank_size, dtype=float)
    dim = tank_size.shape[0]
    water_origin = np.asarray(water_origin, dtype=float)
    water_upper = water_origin + np.asarray(water_size, dtype=float)
    obstacles = [np.asarray(b, dtype=float) for b in (obstacles or [])]

    fluid = lattice(water_origin, water_upper, dp)
    if obstacles:
        fluid = fluid[~inside_boxes(fluid, obstacles)]
    walls = [tank_wall_points(tank_size, dp, layers)]
    walls += [obstacle_points(b, dp, dim) for b in obstacles]
    wall = np.concatenate(walls)
    if obstacles:
        # An obstacle on the floor overlaps the floor layers; keep one particle per site.
        wall = np.unique(np.round(wall / (0.5 * dp)).astype(np.int64), axis=0) * (0.5 * dp)

    b_coeff = tait_coefficient(c0, rho0, gamma)
    surface = water_upper[-1]
    positions = np.concatenate([fluid, wall])
    depth = np.clip(surface - positions[:, -1], 0.0, None)
    density = hydrostatic_density(depth, rho0, gravity, b_coeff, gamma)
    kind = np.concatenate([np.full(len(fluid), FLUID), np.full(len(wall), WALL)]).astype(np.int8)
    n = positions.shape[0]
    return Particles(
        position=positions,
        velocity=np.zeros((n, dim)),
        density=density,
        pressure=b_coeff * ((density / rho0) ** gamma - 1.0),
        mass=np.full(n, rho0 * dp**dim),
        kind=kind,
    )
