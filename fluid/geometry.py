"""Geometry builders: particle lattices for water blocks, tanks and solid obstacles.

All lattices share one grid: points sit at ``dp/2 + k·dp`` from the tank's inner walls, so a wall
surface lies halfway between the last fluid particle and the first wall particle (as the Adami
wall boundary assumes), and wall particles continue the lattice outwards.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fluid.bodies import BodyParticles, inside_cylinder
from fluid.equations import hydrostatic_density, tait_coefficient
from fluid.particles import BODY, FLUID, INFLOW, OUTFLOW, WALL, Particles

#: A wall lattice point within this many dp of a body particle is covered by the body and
#: dropped: just over 1/2, so that a point exactly dp/2 from a body particle counts as covered.
WALL_COVER = 0.51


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


AXIS_TYPES = ("walls", "periodic", "open")


@dataclass
class FlowDomain:
    """The particles of a flow domain, and what the run needs to know about them.

    Attributes
    ----------
    particles:
        Fluid, wall, buffer and body particles.
    lower, upper:
        The box the particles stay in (m); along a periodic axis exactly one period.
    body_surfaces:
        Per body (in body_id order): the identities of its surface particles, their outward
        normals and the surface each carries (length in 2D, area in 3D).
    """

    particles: Particles
    lower: np.ndarray
    upper: np.ndarray
    body_surfaces: list[dict[str, np.ndarray]]


def build_flow_domain(
    size: np.ndarray,
    water_level: float,
    dp: float,
    rho0: float,
    c0: float,
    gravity: float,
    layers: int,
    axes: tuple[str, ...],
    lid: bool,
    buffer_width: float,
    bodies: list[BodyParticles] | None = None,
    gamma: float = 7.0,
    headroom: float = 0.0,
) -> FlowDomain:
    """A rectangular flow domain [0, size] with, per axis, walls, a period or open ends.

    - "walls": ``layers`` of wall particles beyond both sides; along the last (vertical) axis
      only below the floor, plus a lid above the top when ``lid`` is set (otherwise the top is
      a free surface and the side walls rise to the domain top).
    - "periodic": nothing; the lattice tiles the period (size must be a multiple of dp).
    - "open" (x only): an inflow buffer in [−width, 0) and an outflow buffer in
      (size, size + width], on the fluid's lattice. Walls along other axes run through them.

    Fluid fills the domain up to ``water_level`` along the last axis, outside every body. Bodies
    are given as particle sets (e.g. :func:`fluid.bodies.cylinder_rings_2d`); body i gets
    body_id i. Densities start hydrostatic below the water level when there is gravity.
    """
    size = np.asarray(size, dtype=float)
    dim = size.shape[0]
    bodies = bodies or []
    last = dim - 1
    lo = np.zeros(dim)
    hi = size.copy()
    for k, kind in enumerate(axes):
        if kind == "walls":
            lo[k] = -layers * dp
            hi[k] = size[k] + (layers * dp if (k < last or lid) else headroom)
        elif kind == "open":
            lo[k] = -buffer_width
            hi[k] = size[k] + buffer_width
    points = lattice(lo, hi, dp)
    outside_wall = np.zeros(points.shape[0], dtype=bool)
    for k, kind in enumerate(axes):
        if kind == "walls":
            top = size[k] if (k < last or lid) else np.inf
            outside_wall |= (points[:, k] < 0.0) | (points[:, k] > top)
    wet = points[:, last] < water_level
    x = points[:, 0]
    open_x = axes[0] == "open"
    inflow = ~outside_wall & wet & open_x & (x < 0.0)
    outflow = ~outside_wall & wet & open_x & (x > size[0])
    fluid = ~outside_wall & wet & ~inflow & ~outflow
    for body in bodies:
        inside = _inside_body(points, body, dp)
        fluid &= ~inside
        inflow &= ~inside
        outflow &= ~inside
        walls = np.flatnonzero(outside_wall)
        outside_wall[walls[_wall_points_covered(points[walls], body, dp)]] = False
    groups = [(points[fluid], FLUID), (points[outside_wall], WALL), (points[inflow], INFLOW),
              (points[outflow], OUTFLOW)]
    positions = [g for g, _ in groups]
    kinds = [np.full(len(g), k, dtype=np.int8) for g, k in groups]
    body_ids = [np.full(len(g), -1, dtype=np.int32) for g, _ in groups]
    offset = sum(len(g) for g in positions)
    body_surfaces = []
    for i, body in enumerate(bodies):
        positions.append(body.position)
        kinds.append(np.full(len(body), BODY, dtype=np.int8))
        body_ids.append(np.full(len(body), i, dtype=np.int32))
        surface = np.flatnonzero(body.surface)
        body_surfaces.append({"ident": (offset + surface).astype(np.int64),
                              "normal": body.normal[surface], "area": body.area[surface]})
        offset += len(body)
    position = np.concatenate(positions)
    kind = np.concatenate(kinds)
    b_coeff = tait_coefficient(c0, rho0, gamma)
    depth = np.clip(water_level - position[:, last], 0.0, None) if gravity > 0.0 else (
        np.zeros(position.shape[0]))
    density = hydrostatic_density(depth, rho0, gravity, b_coeff, gamma)
    n = position.shape[0]
    particles = Particles(
        position=position, velocity=np.zeros((n, dim)), density=density,
        pressure=b_coeff * ((density / rho0) ** gamma - 1.0),
        mass=np.full(n, rho0 * dp**dim), kind=kind, body_id=np.concatenate(body_ids),
    )
    box_lower = np.where([a == "periodic" for a in axes], 0.0, lo - dp)
    box_upper = np.where([a == "periodic" for a in axes], size, hi + dp)
    return FlowDomain(particles, box_lower, box_upper, body_surfaces)


def box_wall_frame(points: np.ndarray, faces: list[tuple[int, float, int, float]]
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(normal, depth) of wall particles behind the inner faces of a box: the unit vector from
    each point to the nearest point of the region inside every face, and its distance there
    (the box's signed distance). ``faces`` are (axis, coordinate, side, below) as in
    :attr:`fluid.simulation.Simulation.wall_faces`: the wall lies beyond ``coordinate`` on
    ``side`` (+1 above, −1 below), for points lower than ``below`` on the last axis. A point
    behind no face (an obstacle inside the box) gets depth 0 and a zero normal."""
    points = np.asarray(points, dtype=float)
    excess = np.zeros_like(points)
    last = points.shape[1] - 1
    for axis, coordinate, side, below in faces:
        beyond = side * (points[:, axis] - coordinate)
        counts = (beyond > 0.0) & (points[:, last] < below)
        excess[counts, axis] = side * beyond[counts]
    depth = np.linalg.norm(excess, axis=1)
    normal = np.zeros_like(points)
    framed = depth > 0.0
    normal[framed] = -excess[framed] / depth[framed, None]
    return normal, depth


def body_wall_frame(body: BodyParticles, dp: float) -> tuple[np.ndarray, np.ndarray]:
    """(normal, depth) of a body's particles: the outward normal and (layer + ½)·dp, the
    depth of ring k below the surface r = R (:func:`fluid.bodies.cylinder_rings_2d`). A bar's
    rows are spaced by dx, dy within a few per cent of dp, which this takes as dp."""
    return np.array(body.normal, dtype=float), (np.asarray(body.layer) + 0.5) * dp


def _inside_body(points: np.ndarray, body: BodyParticles, dp: float) -> np.ndarray:
    """Lattice points covered by a body: those nearer than dp/2 to the region its particles
    fill, i.e. inside its surface (which lies dp/2 outside the outermost particles).

    A body with an ``inside`` callable (a non-circular shape) is judged by it, at clearance 0,
    and also loses the points nearer than dp/2 to any of its particles (where a lattice row of
    the body is spaced below dp). Otherwise the body is taken as the disc (2D) or vertical
    cylinder (3D) that its outermost particles describe."""
    if body.inside is not None:
        return np.asarray(body.inside(points, 0.0), dtype=bool) | _near_particles(
            points, body.position, 0.5 * dp)
    centre, radius = _outer_circle(body)
    return inside_cylinder(points, centre, radius + 0.5 * dp)


def _wall_points_covered(points: np.ndarray, body: BodyParticles, dp: float) -> np.ndarray:
    """Wall lattice points that a body through a wall (a pier through the floor or a lid)
    replaces: those within WALL_COVER·dp of one of its particles, and those inside its
    outermost particles (its core, which holds no particles where a pier has fewer rings than
    R/dp).

    The fluid's rule, cutting the lattice at the body's surface (r < R), leaves vertical
    channels in the wall beside a round body, wider than the lattice's own, at the angles where
    the square lattice's nearest points fall just inside the circle: fluid sank into the bed
    through them at current-re5e4-3d's pier (t = 0.4-2 s). A non-circular body (2D, clear of
    the walls in every case) keeps the fluid's rule."""
    if body.inside is not None:
        return _inside_body(points, body, dp)
    centre, radius = _outer_circle(body)
    return inside_cylinder(points, centre, radius) | _near_particles(
        points, body.position, WALL_COVER * dp)


def _outer_circle(body: BodyParticles) -> tuple[np.ndarray, float]:
    """Centre (x, y) and radius of the circle through a round body's outermost particles: the
    disc (2D) or the vertical cylinder's cross-section (3D)."""
    surface = body.position[body.surface, :2]
    centre = body.position[:, :2].mean(axis=0)
    return centre, float(np.max(np.linalg.norm(surface - centre, axis=1)))


def _near_particles(points: np.ndarray, particles: np.ndarray, distance: float,
                    chunk: int = 512) -> np.ndarray:
    """Mask of the points nearer than ``distance`` to any of ``particles`` (brute force over
    the points in the particles' bounding box grown by ``distance``)."""
    mask = np.zeros(points.shape[0], dtype=bool)
    lower = particles.min(axis=0) - distance
    upper = particles.max(axis=0) + distance
    candidates = np.flatnonzero(np.all((points > lower) & (points < upper), axis=1))
    # Chunks of points sorted along the last axis span little of it, so each is compared only
    # with the particles near its own box (a tall pier's levels far from a wall drop out).
    candidates = candidates[np.argsort(points[candidates, -1], kind="stable")]
    limit = distance * distance
    for start in range(0, candidates.size, chunk):
        block = candidates[start:start + chunk]
        box = points[block]
        near = particles[np.all((particles > box.min(axis=0) - distance)
                                & (particles < box.max(axis=0) + distance), axis=1)]
        if near.shape[0] == 0:
            continue
        d2 = np.sum((box[:, None, :] - near[None, :, :]) ** 2, axis=2)
        mask[block] = np.min(d2, axis=1) < limit
    return mask
