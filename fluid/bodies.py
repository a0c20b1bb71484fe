"""Rigid bodies made of boundary particles: circular cylinders in 2D and vertical ones in 3D,
and in 2D a cylinder with a bar behind it (:func:`cylinder_bar_2d`).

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

from collections.abc import Callable
from dataclasses import dataclass, field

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
    surface:  (N,) True where the particle carries part of the surface (area > 0): the
              outermost ring of a cylinder.
    layer:    (N,) ring index k, 0 on the outermost ring (for a bar, rows from its surface).
    inside:   optional callable ``inside(points, clearance) -> mask`` of the points (N, dim)
              that lie inside the body's region grown by ``clearance`` (m); set for shapes
              that are not circular (:func:`cylinder_bar_2d`). None: the region is the disc
              (2D) or vertical cylinder (3D) that the outermost particles describe.
    side_normal, side_offset: (N, dim) and (N,), the face each particle serves when the body
              is two-sided (:func:`fluid.pairloop.adami_wall_state`): the fluid at x is on
              particle w's own side where side_normal_w·(x − x_w) + side_offset_w ≥ 0, i.e.
              beyond the plane through the body's middle (its axis, or a bar's mid-plane). A
              zero normal leaves the particle one-sided.
    """

    position: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    surface: np.ndarray
    layer: np.ndarray
    inside: Callable[[np.ndarray, float], np.ndarray] | None = field(
        default=None, repr=False, compare=False)
    side_normal: np.ndarray | None = field(default=None, repr=False, compare=False)
    side_offset: np.ndarray | None = field(default=None, repr=False, compare=False)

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
    position = np.concatenate(positions)
    normal = np.concatenate(normals)
    return BodyParticles(
        position=position,
        normal=normal,
        area=np.concatenate(areas),
        surface=layer == 0,
        layer=layer,
        # two-sided: the far side is beyond the plane through the axis
        side_normal=normal,
        side_offset=np.linalg.norm(position - center, axis=1),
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
        side_normal=normal,
        side_offset=np.tile(ring.side_offset, n_z),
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


def bar_root_offset(radius: float, bar_thickness: float) -> float:
    """x − cx where a bar of thickness t on a cylinder's centreline leaves the cylinder:
    sqrt(R² − (t/2)²)."""
    return float(np.sqrt(radius**2 - (0.5 * bar_thickness) ** 2))


def _check_bar(radius: float, bar_length: float, bar_thickness: float) -> None:
    if not bar_length > 0.0:
        raise ValueError(f"bar_length must be positive, got {bar_length}")
    if not 0.0 < bar_thickness < 2.0 * radius:
        raise ValueError(f"bar_thickness must lie in (0, diameter = {2.0 * radius}), got "
                         f"{bar_thickness}")


def cylinder_bar_2d(center: ArrayLike, radius: float, dp: float, layers: int,
                    bar_length: float, bar_thickness: float) -> BodyParticles:
    """A circular cylinder with a rectangular bar behind it (+x): the Turek & Hron (2006) body.

    Geometry: a disc of radius R about (cx, cy), and a bar of thickness t whose centreline is
    y = cy, from the cylinder to its tip at x_tip = cx + R + bar_length (bar_length is measured
    from the cylinder's downstream point cx + R, as in the benchmark: 0.35 for the tip at 0.6).
    The bar leaves the cylinder at x_clamp = cx + sqrt(R² − (t/2)²) (0.248990 for the
    benchmark, R = 0.05, t = 0.02); its free length is L_b = x_tip − x_clamp.

    Particles, the cylinder's first, then the bar's:

    - the cylinder: :func:`cylinder_rings_2d`, unchanged in position. The bar covers the arc
      |θ| < θ_c = asin(t / 2R) of the surface r = R. Each outer-ring particle j stands for the
      arc [θ_j − π/n_0, θ_j + π/n_0]; its area becomes the length R·Δθ of that arc that lies
      outside the covered one. A particle whose arc is covered entirely (it sits under the bar
      root, inside the union) gets area 0 and surface False; one whose arc is covered in part
      keeps surface True with the shorter length. The cylinder's areas then add up to the
      uncovered perimeter 2πR − 2Rθ_c exactly.
    - the bar: a Cartesian lattice of n_x × n_y particles at
      x_i = x_clamp + (i + ½) dx, i = 0 … n_x − 1, with n_x = max(1, round(L_b / dp)), dx = L_b/n_x
      y_j = cy − t/2 + (j + ½) dy, j = 0 … n_y − 1, with n_y = max(1, round(t / dp)), dy = t/n_y
      so its last column lies dx/2 inside the tip and its outer rows dy/2 inside the faces,
      as the cylinder's outer ring lies dp/2 inside r = R. The bar is thin: all its rows are
      body particles, with no requirement that they fill the kernel support. n_y ≥ 2 is
      required (t ≥ 1.5 dp), since one row cannot carry both faces.

    Surface of the bar (layer 0): the top row (normal (0, 1), area dx), the bottom row
    ((0, −1), dx) and the tip column ((1, 0), dy). Corner rule: each tip corner belongs to
    both its row and the tip column and carries both patches, area dx + dy, with the normal
    (1, ±1)/√2. So Σ area over the bar is 2 n_x dx + n_y dy = 2 L_b + t exactly, and the
    whole body's Σ area is the union's perimeter, 2πR − 2R asin(t/2R) + 2 L_b + t, exactly
    (up to round-off). Σ area·n is not exactly 0: a corner's area·n is (dx + dy)(1, ±1)/√2
    where its two patches give (dy, ±dx), so the corners leave √2 (dx + dy) − 2 dy along +x,
    (2√2 − 2) dp ≈ 0.83 dp when dx = dy = dp (the ±y parts cancel); and the cylinder's
    particles carry the normal at their centre, not the mean over their (partly covered) arc.

    Other bar particles: surface False, area 0, layer = distance in rows or columns to the
    nearest of the top row, bottom row and tip column, normal that surface's (the root end,
    against the cylinder, is not a surface).

    A cylinder particle with no area that lies within dp/2 of a bar particle (possible for a
    thick bar, whose root cuts deep into the cylinder) is dropped, so that no two particles
    duplicate a site. For the benchmark at dp = 0.01, 0.005 and 0.0025 none is dropped.

    Two-sided (``side_normal``, ``side_offset``): the rows under the top and bottom faces split
    the fluid at the bar's mid-plane y = cy, so that the fluid on each face meets the whole
    bar in that face's state; the tip column and the cylinder stay one-sided.

    The returned body's ``inside`` is :func:`inside_cylinder_bar` for this shape.
    """
    _check(radius, dp, layers)
    _check_bar(radius, bar_length, bar_thickness)
    center = np.asarray(center, dtype=float).reshape(2)
    cx, cy = center
    half = 0.5 * bar_thickness
    x_clamp = cx + bar_root_offset(radius, bar_thickness)
    bar_free = cx + radius + bar_length - x_clamp
    n_x = max(1, int(round(bar_free / dp)))
    n_y = max(1, int(round(bar_thickness / dp)))
    if n_y < 2:
        raise ValueError(f"bar_thickness = {bar_thickness} gives {n_y} row of particles at "
                         f"dp = {dp}; the bar needs at least 2 rows (bar_thickness ≥ 1.5 dp)")
    dx, dy = bar_free / n_x, bar_thickness / n_y

    # The cylinder, with the arc under the bar root taken off its outer-ring areas.
    cyl = cylinder_rings_2d(center, radius, dp, layers)
    area = cyl.area.copy()
    outer = np.flatnonzero(cyl.layer == 0)
    half_patch = np.pi / outer.size
    rel = cyl.position[outer] - center
    theta = np.arctan2(rel[:, 1], rel[:, 0])
    theta_c = np.arcsin(half / radius)
    covered = np.clip(np.minimum(theta + half_patch, theta_c)
                      - np.maximum(theta - half_patch, -theta_c), 0.0, None)
    exposed = 2.0 * half_patch - covered
    exposed[exposed < 1e-9 * half_patch] = 0.0
    area[outer] = radius * exposed
    surface = area > 0.0

    # The bar lattice, column by column (y fastest).
    i, j = np.meshgrid(np.arange(n_x), np.arange(n_y), indexing="ij")
    i, j = i.ravel(), j.ravel()
    bar_position = np.stack([x_clamp + (i + 0.5) * dx, cy - half + (j + 0.5) * dy], axis=1)
    to_top, to_bottom, to_tip = n_y - 1 - j, j, n_x - 1 - i
    bar_layer = np.minimum(np.minimum(to_top, to_bottom), to_tip).astype(np.int64)
    bar_normal = np.zeros((i.size, 2))
    bar_normal[to_top == bar_layer, 1] += 1.0
    bar_normal[to_bottom == bar_layer, 1] -= 1.0
    bar_normal[to_tip == bar_layer, 0] += 1.0
    length = np.linalg.norm(bar_normal, axis=1)
    bar_normal[length == 0.0] = (1.0, 0.0)  # a middle row equidistant from both faces
    bar_normal /= np.linalg.norm(bar_normal, axis=1)[:, None]
    bar_area = dx * ((to_top == 0).astype(float) + (to_bottom == 0)) + dy * (to_tip == 0)
    bar_surface = bar_layer == 0

    # Two-sided: the bar's face rows split at its mid-plane y = cy; the tip column, where
    # the two faces' flows meet, and the cylinder stay one-sided.
    bar_side_normal = np.zeros_like(bar_normal)
    face = (bar_normal[:, 0] == 0.0) & (bar_normal[:, 1] != 0.0)
    bar_side_normal[face] = bar_normal[face]
    bar_side_offset = np.where(face, np.abs(bar_position[:, 1] - cy), 0.0)

    # No duplicate sites: drop area-less cylinder particles within dp/2 of the bar.
    keep = np.ones(len(cyl), dtype=bool)
    near = np.flatnonzero((cyl.position[:, 0] > x_clamp - dp) & (
        np.abs(cyl.position[:, 1] - cy) < half + dp) & ~surface)
    if near.size:
        d2 = np.sum((cyl.position[near, None, :] - bar_position[None, :, :]) ** 2, axis=2)
        keep[near[np.min(d2, axis=1) < (0.5 * dp) ** 2]] = False

    return BodyParticles(
        position=np.concatenate([cyl.position[keep], bar_position]),
        normal=np.concatenate([cyl.normal[keep], bar_normal]),
        area=np.concatenate([area[keep], bar_area]),
        surface=np.concatenate([surface[keep], bar_surface]),
        layer=np.concatenate([cyl.layer[keep], bar_layer]),
        side_normal=np.concatenate([np.zeros((int(keep.sum()), 2)), bar_side_normal]),
        side_offset=np.concatenate([np.zeros(int(keep.sum())), bar_side_offset]),
        inside=_CylinderBarRegion((float(cx), float(cy)), float(radius), float(bar_length),
                                  float(bar_thickness)),
    )


def inside_cylinder_bar(points: ArrayLike, center: ArrayLike, radius: float, bar_length: float,
                        bar_thickness: float, clearance: float = 0.0) -> np.ndarray:
    """Mask of points inside the union of the disc |x − c| < R and the bar rectangle
    [cx, cx + R + bar_length] × [cy − t/2, cy + t/2], grown by ``clearance`` (the points
    nearer than clearance to it). ``points`` is (N, 2) or (N, 3); only x and y count."""
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"points must be (N, 2) or (N, 3), got shape {points.shape}")
    center = np.asarray(center, dtype=float).ravel()[:2]
    disc = inside_cylinder(points, center, radius, clearance)
    x, y = points[:, 0], np.abs(points[:, 1] - center[1])
    x0, x1, half = center[0], center[0] + radius + bar_length, 0.5 * bar_thickness
    strictly = (x > x0) & (x < x1) & (y < half)
    gap_x = np.maximum(np.maximum(x0 - x, x - x1), 0.0)
    gap_y = np.maximum(y - half, 0.0)
    return disc | strictly | (np.hypot(gap_x, gap_y) < clearance)


@dataclass(frozen=True)
class _CylinderBarRegion:
    """``BodyParticles.inside`` of a cylinder-bar body (a plain object, so that it pickles)."""

    center: tuple[float, float]
    radius: float
    bar_length: float
    bar_thickness: float

    def __call__(self, points: np.ndarray, clearance: float = 0.0) -> np.ndarray:
        return inside_cylinder_bar(points, self.center, self.radius, self.bar_length,
                                   self.bar_thickness, clearance)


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
