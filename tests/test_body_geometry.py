"""Boundary-particle bodies: cylinder rings (radii, spacing, normals, surface measure, masks)
and the Turek & Hron cylinder with a bar."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from coupling.config import ConfigError, load_case
from coupling.runner import body_particle_sets
from fluid.bodies import (
    BodyParticles,
    body_surface_area,
    cylinder_bar_2d,
    cylinder_rings_2d,
    inside_cylinder,
    inside_cylinder_bar,
    vertical_cylinder_3d,
)
from fluid.geometry import build_flow_domain
from fluid.particles import BODY, FLUID, WALL

CENTER = np.array([1.3, -0.4])
R, DP, LAYERS = 0.5, 0.02, 4


@pytest.fixture(scope="module")
def rings() -> BodyParticles:
    return cylinder_rings_2d(CENTER, R, DP, LAYERS)


def test_layer_count_and_radii(rings):
    assert sorted(set(rings.layer.tolist())) == list(range(LAYERS))
    radius = np.linalg.norm(rings.position - CENTER, axis=1)
    for k in range(LAYERS):
        np.testing.assert_allclose(radius[rings.layer == k], R - (k + 0.5) * DP, rtol=1e-12)
    # The surface r = R lies dp/2 outside the outer ring.
    assert np.max(radius) == pytest.approx(R - 0.5 * DP, rel=1e-12)


def test_ring_counts(rings):
    for k in range(LAYERS):
        expected = round(2.0 * math.pi * (R - (k + 0.5) * DP) / DP)
        assert np.count_nonzero(rings.layer == k) == expected


def test_spacing_along_each_ring_is_dp(rings):
    for k in range(LAYERS):
        ring = rings.position[rings.layer == k] - CENTER
        theta = np.sort(np.arctan2(ring[:, 1], ring[:, 0]))
        gaps = np.diff(np.concatenate([theta, theta[:1] + 2.0 * math.pi]))
        r_k = R - (k + 0.5) * DP
        chord = 2.0 * r_k * np.sin(0.5 * gaps)
        np.testing.assert_allclose(chord, DP, rtol=0.05)
        np.testing.assert_allclose(gaps, gaps[0], rtol=1e-9)  # equally spaced


def test_rings_are_staggered(rings):
    # Rings of different counts must line up somewhere, so the staggering is checked where it
    # is defined: the particle of ring k-1 at the phase origin of that ring faces a gap of ring
    # k, half a spacing of ring k away from its nearest neighbours.
    for k in range(1, LAYERS):
        outer = rings.position[rings.layer == k - 1] - CENTER
        inner = rings.position[rings.layer == k] - CENTER
        reference = math.atan2(outer[0, 1], outer[0, 0])
        d_angle = np.arctan2(inner[:, 1], inner[:, 0]) - reference
        d_angle = np.abs((d_angle + math.pi) % (2.0 * math.pi) - math.pi)
        half_spacing = math.pi / len(inner)
        assert np.min(d_angle) == pytest.approx(half_spacing, rel=1e-9)


def test_normals_unit_and_outward(rings):
    np.testing.assert_allclose(np.linalg.norm(rings.normal, axis=1), 1.0, rtol=1e-12)
    outward = np.sum(rings.normal * (rings.position - CENTER), axis=1)
    assert np.all(outward > 0.0)
    radial = (rings.position - CENTER) / np.linalg.norm(rings.position - CENTER, axis=1)[:, None]
    np.testing.assert_allclose(rings.normal, radial, atol=1e-12)


def test_surface_flags_and_area_2d(rings):
    np.testing.assert_array_equal(rings.surface, rings.layer == 0)
    assert np.all(rings.area[~rings.surface] == 0.0)
    n0 = np.count_nonzero(rings.surface)
    np.testing.assert_allclose(rings.area[rings.surface], 2.0 * math.pi * R / n0, rtol=1e-14)
    assert body_surface_area(rings) == pytest.approx(2.0 * math.pi * R, rel=1e-12)
    assert len(rings) == rings.position.shape[0] == rings.area.shape[0]


def test_rings_stop_at_axis():
    body = cylinder_rings_2d([0.0, 0.0], 0.05, 0.02, 10)  # r_k = 0.04, 0.02, 0.0 -> 2 rings
    assert sorted(set(body.layer.tolist())) == [0, 1]
    assert np.all(np.linalg.norm(body.position, axis=1) > 0.0)
    assert body_surface_area(body) == pytest.approx(2.0 * math.pi * 0.05, rel=1e-12)


@pytest.mark.parametrize("radius, dp, layers", [(0.01, 0.02, 2), (0.5, 0.0, 2), (0.5, 0.02, 0)])
def test_bad_arguments_raise(radius, dp, layers):
    with pytest.raises(ValueError):
        cylinder_rings_2d([0.0, 0.0], radius, dp, layers)


def test_vertical_cylinder_3d():
    z_levels = 0.01 + DP * np.arange(7)
    body = vertical_cylinder_3d(CENTER, R, DP, LAYERS, z_levels)
    ring = cylinder_rings_2d(CENTER, R, DP, LAYERS)
    assert body.position.shape == (len(ring) * len(z_levels), 3)
    assert sorted(set(body.layer.tolist())) == list(range(LAYERS))
    for z in z_levels:
        level = np.isclose(body.position[:, 2], z)
        assert np.count_nonzero(level) == len(ring)
        np.testing.assert_allclose(body.position[level, :2], ring.position, rtol=1e-14)
    np.testing.assert_allclose(body.normal[:, 2], 0.0)
    np.testing.assert_allclose(np.linalg.norm(body.normal, axis=1), 1.0, rtol=1e-12)
    assert np.all(np.sum(body.normal[:, :2] * (body.position[:, :2] - CENTER), axis=1) > 0.0)
    n0 = np.count_nonzero(ring.surface)
    np.testing.assert_allclose(body.area[body.surface], 2.0 * math.pi * R / n0 * DP, rtol=1e-14)
    assert body_surface_area(body) == pytest.approx(
        2.0 * math.pi * R * (DP * len(z_levels)), rel=1e-12)


def test_inside_cylinder_2d_and_3d():
    points = np.array([
        [1.3, -0.4],           # axis
        [1.3 + 0.49, -0.4],    # just inside
        [1.3, -0.4 + 0.51],    # just outside
        [1.3 + 0.6, -0.4],     # outside
    ])
    np.testing.assert_array_equal(inside_cylinder(points, CENTER, R),
                                  [True, True, False, False])
    np.testing.assert_array_equal(inside_cylinder(points, CENTER, R, clearance=0.02),
                                  [True, True, True, False])
    points_3d = np.column_stack([points, [5.0, -3.0, 0.0, 1.0]])  # z is ignored
    np.testing.assert_array_equal(inside_cylinder(points_3d, CENTER, R),
                                  [True, True, False, False])
    body = cylinder_rings_2d(CENTER, R, DP, LAYERS)
    assert np.all(inside_cylinder(body.position, CENTER, R))


# --- The Turek & Hron (2006) body: a cylinder with a bar behind it ------------------------------

TH_CENTER, TH_R, TH_BAR, TH_T = np.array([0.2, 0.2]), 0.05, 0.35, 0.02
TH_CLAMP = 0.2 + math.sqrt(TH_R**2 - (0.5 * TH_T) ** 2)  # 0.248990
TH_FREE = 0.6 - TH_CLAMP                                  # L_b, root to tip
TH_PERIMETER = 2.0 * math.pi * TH_R - 2.0 * TH_R * math.asin(TH_T / (2.0 * TH_R)) + (
    2.0 * TH_FREE + TH_T)                                  # arc outside the bar + the bar


def _turek_hron(dp: float, layers: int = 4) -> BodyParticles:
    return cylinder_bar_2d(TH_CENTER, TH_R, dp, layers, TH_BAR, TH_T)


def _bar_part(body: BodyParticles, dp: float, layers: int = 4) -> slice:
    n_cylinder = len(cylinder_rings_2d(TH_CENTER, TH_R, dp, layers))
    return slice(n_cylinder, len(body))


def _min_distance(a: np.ndarray, b: np.ndarray | None = None) -> float:
    d = np.linalg.norm(a[:, None, :] - (a if b is None else b)[None, :, :], axis=2)
    if b is None:
        np.fill_diagonal(d, np.inf)
    return float(d.min())


def test_cylinder_bar_geometry():
    dp = 0.005
    body = _turek_hron(dp)
    assert TH_CLAMP == pytest.approx(0.248990, abs=1e-6)
    bar = _bar_part(body, dp)
    # The cylinder's particles first, unmoved; then the bar's lattice.
    np.testing.assert_array_equal(body.position[:bar.start],
                                  cylinder_rings_2d(TH_CENTER, TH_R, dp, 4).position)
    x, y = body.position[bar, 0], body.position[bar, 1]
    assert np.all((x > TH_CLAMP) & (x < 0.6) & (y > 0.19) & (y < 0.21))
    n_x, n_y = round(TH_FREE / dp), round(TH_T / dp)
    dx, dy = TH_FREE / n_x, TH_T / n_y
    assert len(body) - bar.start == n_x * n_y
    assert x.max() == pytest.approx(0.6 - 0.5 * dx, rel=1e-12)
    assert x.min() == pytest.approx(TH_CLAMP + 0.5 * dx, rel=1e-12)
    assert y.max() == pytest.approx(0.21 - 0.5 * dy, rel=1e-12)
    # Surface of the bar: top and bottom rows and the tip column; corners carry dx + dy.
    surface, area, normal = body.surface[bar], body.area[bar], body.normal[bar]
    assert np.count_nonzero(surface) == 2 * n_x + n_y - 2
    assert np.all(area[~surface] == 0.0) and np.all(body.layer[bar][~surface] >= 1)
    assert np.all(body.layer[bar][surface] == 0)
    corner = surface & np.isclose(x, x.max()) & np.isclose(np.abs(y - 0.2), 0.01 - 0.5 * dy)
    assert np.count_nonzero(corner) == 2
    np.testing.assert_allclose(area[corner], dx + dy, rtol=1e-12)
    np.testing.assert_allclose(np.abs(normal[corner]), 1.0 / math.sqrt(2.0), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(body.normal, axis=1), 1.0, rtol=1e-12)
    assert float(np.sum(area)) == pytest.approx(2.0 * TH_FREE + TH_T, abs=1e-12)
    # The whole body: the union's perimeter (the covered arc taken off the cylinder).
    total = body_surface_area(body)
    assert abs(total / TH_PERIMETER - 1.0) < 0.02
    assert total == pytest.approx(TH_PERIMETER, rel=1e-9)
    covered = ~body.surface[:bar.start] & (body.layer[:bar.start] == 0)
    assert np.count_nonzero(covered) > 0
    assert np.all(body.position[:bar.start][covered, 0] > 0.2)
    # A closed surface: Σ area·n ≈ 0 (what is left is the corners' (2√2 − 2) dp along x).
    closure = np.linalg.norm(np.sum(body.area[:, None] * body.normal, axis=0)) / TH_PERIMETER
    assert closure < 5e-3


@pytest.mark.parametrize("dp", [0.01, 0.005, 0.0025])
def test_cylinder_bar_has_no_duplicate_particles(dp):
    body = _turek_hron(dp)
    assert _min_distance(body.position) > 0.5 * dp
    assert len(body) - _bar_part(body, dp).start == round(TH_FREE / dp) * round(TH_T / dp)
    assert body_surface_area(body) == pytest.approx(TH_PERIMETER, rel=1e-9)


def test_inside_cylinder_bar():
    points = np.array([
        [0.2, 0.2],      # centre
        [0.5, 0.205],    # in the bar
        [0.5, 0.215],    # above the bar
        [0.599, 0.2],    # just inside the tip
        [0.605, 0.2],    # just beyond the tip
        [0.2, 0.26],     # above the cylinder
        [0.1, 0.2],      # upstream
    ])
    args = (TH_CENTER, TH_R, TH_BAR, TH_T)
    np.testing.assert_array_equal(inside_cylinder_bar(points, *args),
                                  [True, True, False, True, False, False, False])
    np.testing.assert_array_equal(inside_cylinder_bar(points, *args, clearance=0.012),
                                  [True, True, True, True, True, True, False])
    body = _turek_hron(0.005)
    assert np.all(inside_cylinder_bar(body.position, *args))
    np.testing.assert_array_equal(body.inside(points, 0.012),
                                  inside_cylinder_bar(points, *args, clearance=0.012))
    again = pickle.loads(pickle.dumps(body))
    np.testing.assert_array_equal(again.inside(points, 0.0), body.inside(points, 0.0))


@pytest.mark.parametrize("bar_length, thickness", [
    (TH_BAR, TH_T),        # the benchmark: dx ≈ dy = dp
    (TH_BAR, 0.018),       # dy < dp, rows off the fluid lattice
    (0.352495, TH_T),      # dx < dp, the tip 5 µm short of a lattice point
])
def test_flow_domain_around_the_cylinder_bar(bar_length, thickness):
    dp = 0.005
    body = cylinder_bar_2d(TH_CENTER, TH_R, dp, 4, bar_length, thickness)
    domain = build_flow_domain(np.array([0.8, 0.41]), 0.41, dp, 1000.0, 3.0, 0.0, 3,
                               ("walls", "walls"), True, 0.0, [body])
    p = domain.particles
    fluid = p.position[p.kind == FLUID]
    # No fluid inside the bar or the cylinder, none nearer than dp/2 to a body particle.
    assert not np.any(inside_cylinder_bar(fluid, TH_CENTER, TH_R, bar_length, thickness))
    near = fluid[np.all(np.abs(fluid - [0.4, 0.2]) < [0.25, 0.08], axis=1)]
    assert _min_distance(near, body.position) >= 0.5 * dp - 1e-12
    # ... but the fluid reaches the body: the lattice points just outside the faces survive.
    def survives(x, y):
        return np.any(np.all(np.abs(fluid - [x, y]) < 1e-9, axis=1))

    assert survives(0.4025, 0.2125) and survives(0.4025, 0.1875)
    assert survives(0.1475, 0.2025)   # upstream of the cylinder, dp/2 outside r = R
    tip = 0.25 + bar_length
    x_out = dp * (math.ceil(tip / dp - 0.5) + 0.5)  # first lattice column beyond the tip
    last_column = tip - 0.5 * (tip - TH_CLAMP) / round((tip - TH_CLAMP) / dp)
    assert survives(x_out, 0.2025) == (x_out - last_column >= 0.5 * dp)
    assert survives(x_out + dp, 0.2025)
    ident = domain.body_surfaces[0]["ident"]
    assert np.all(p.kind[ident] == BODY)
    assert float(np.sum(domain.body_surfaces[0]["area"])) == pytest.approx(
        body_surface_area(body), rel=1e-12)


@pytest.mark.parametrize("radius, bar_length, thickness, dp", [
    (0.05, 0.0, 0.02, 0.005),     # no bar
    (0.05, 0.35, 0.1, 0.005),     # as thick as the cylinder
    (0.05, 0.35, 0.006, 0.005),   # one row of particles
])
def test_cylinder_bar_bad_arguments_raise(radius, bar_length, thickness, dp):
    with pytest.raises(ValueError):
        cylinder_bar_2d(TH_CENTER, radius, dp, 3, bar_length, thickness)


TH_CASE = """
[case]
type = "flow"
[geometry]
tank_size = [0.8, 0.41]
water_origin = [0.0, 0.0]
water_size = [0.8, 0.41]
[boundaries]
x = "open"
y = "walls"
lid = true
[flow]
velocity = 0.2
reference_length = 0.1
[fluid]
dp = 0.005
gravity = 0.0
viscosity = "laminar"
nu = 1.0e-3
[bodies.flag]
shape = "cylinder-bar"
center = [0.2, 0.2]
diameter = 0.1
bar_length = 0.35
bar_thickness = 0.02
"""


def test_cylinder_bar_case_loads_and_builds(tmp_path):
    (tmp_path / "case.toml").write_text(TH_CASE)
    cfg = load_case(tmp_path)
    (_, flag), = cfg.bodies
    assert (flag.shape, flag.bar_length, flag.bar_thickness) == ("cylinder-bar", 0.35, 0.02)
    body, = body_particle_sets(cfg)
    dp = cfg.fluid.dp
    layers = min(cfg.wall_layers, int(0.05 / dp))
    bar = body.position[len(cylinder_rings_2d(TH_CENTER, TH_R, dp, layers)):]
    assert bar.shape == (round(TH_FREE / dp) * round(TH_T / dp), 2)
    assert bar[:, 0].max() == pytest.approx(0.6 - 0.5 * TH_FREE / round(TH_FREE / dp))
    assert body.inside is not None
    assert body_surface_area(body) == pytest.approx(TH_PERIMETER, rel=1e-9)


@pytest.mark.parametrize("change, fragment", [
    ({"bar_thickness": 0.1}, "bodies.flag.bar_thickness"),
    ({"bar_thickness": 0.12}, "bodies.flag.bar_thickness"),
    ({"bar_thickness": 0.0}, "bodies.flag.bar_thickness"),
    ({"bar_thickness": 0.006}, "bodies.flag.bar_thickness"),  # one particle row at dp = 0.005
    ({"bar_length": 0.0}, "bodies.flag.bar_length"),
    ({"bar_length": 0.6}, "bodies.flag.bar_length"),          # the tip beyond x = 0.8
    ({"shape": "cylinder"}, "bodies.flag.bar_length"),        # bar keys without the bar
])
def test_cylinder_bar_config_errors_name_the_key(tmp_path, change, fragment):
    text = TH_CASE
    for key, value in change.items():
        lines = [line for line in text.splitlines() if not line.startswith(f"{key} =")]
        text = "\n".join(lines) + f"\n{key} = {value!r}\n".replace("'", '"')
    (tmp_path / "case.toml").write_text(text)
    with pytest.raises(ConfigError) as err:
        load_case(tmp_path)
    assert fragment in str(err.value)
    assert str(list(change.values())[0]) in str(err.value)


def test_cylinder_bar_is_2d_only(tmp_path):
    text = TH_CASE.replace("tank_size = [0.8, 0.41]", "tank_size = [0.8, 0.41, 0.1]").replace(
        "water_origin = [0.0, 0.0]", "water_origin = [0.0, 0.0, 0.0]").replace(
        "water_size = [0.8, 0.41]", "water_size = [0.8, 0.41, 0.1]").replace(
        'y = "walls"', 'y = "walls"\nz = "walls"')
    (tmp_path / "case.toml").write_text(text)
    with pytest.raises(ConfigError) as err:
        load_case(tmp_path)
    assert "bodies.flag.shape" in str(err.value) and "2D" in str(err.value)


@pytest.mark.parametrize("lid", [False, True])
def test_a_3d_pier_reaches_the_headroom_or_through_the_lid(lid):
    """Under a free surface the pier rises into the headroom; under a lid (a closed channel)
    it stops at the lid's outer wall layer, replacing the lid's particles inside it as it does
    the floor's, so no pier particle lies outside the domain."""
    from coupling.runner import build_simulation

    case = "current-re1e4-3d" if lid else "current-re1e5-3d"
    cfg = load_case(Path(__file__).resolve().parents[1] / "cases" / case, ["fluid.dp=0.025"])
    assert cfg.boundaries.lid == lid
    body, = body_particle_sets(cfg)
    dp, height = cfg.fluid.dp, cfg.geometry.tank_size[-1]
    # Three wall layers at dp = 0.025 m. Lid: the tank top at 0.3 m plus three layers, the
    # topmost particle half a spacing below 0.375 m. Free surface: a 0.4 m tank with 50 %
    # headroom, up to 0.6 m.
    assert cfg.wall_layers == 3
    assert body.position[:, 2].max() == pytest.approx(0.3625 if lid else 0.5875, abs=1e-9)
    sim = build_simulation(cfg)
    p = sim.particles
    assert np.all(p.position[:, 2] < sim.grid.upper[2])
    assert np.all(p.position[:, 2] >= sim.grid.origin[2])
    if lid:
        walls = p.position[p.kind != BODY]
        near_axis = np.hypot(walls[:, 0] - 0.4, walls[:, 1] - 0.4) < 0.5 * 0.1 - 0.5 * dp
        assert not np.any(near_axis & (walls[:, 2] > height))  # the pier replaced the lid there



def _bed_ring(center, r_lo: float, r_hi: float, z_lo: float, z_hi: float,
              step: float) -> np.ndarray:
    """Grid points (cylindrical, spaced about ``step``) of the ring r_lo ≤ r ≤ r_hi about the
    vertical axis through ``center``, at z_lo ≤ z ≤ z_hi."""
    r = np.arange(r_lo, r_hi + 1e-12, step)
    z = np.arange(z_lo, z_hi + 1e-12, step)
    theta = np.arange(0.0, 2.0 * np.pi, step / r_hi)
    rr, tt, zz = np.meshgrid(r, theta, z, indexing="ij")
    return np.stack([center[0] + rr * np.cos(tt), center[1] + rr * np.sin(tt), zz],
                    axis=-1).reshape(-1, 3)


@pytest.mark.parametrize("case", ["current-re5e4-3d", "current-re1e4-3d"])
def test_a_wall_has_no_wider_gap_beside_a_pier_than_elsewhere(case):
    """Where a pier stands on the bed (or meets a lid), the wall's lattice loses only the
    points that the pier's particles cover and those inside its outermost ring. Cutting it at
    the pier's surface (r < R) left eight vertical channels through the bed beside a D/6 pier,
    at the angles where the square lattice's nearest points fall just inside the circle: the
    largest empty ball in the bed's top layer there had a radius of 0.959 dp, against sqrt(3)/2
    = 0.866 dp in the flat bed, and fluid sank into the bed beside the pier
    (current-re5e4-3d). Measured now: 0.866 dp beside it too, at the bed and at the lid."""
    from scipy.spatial import cKDTree

    cfg = load_case(Path(__file__).resolve().parents[1] / "cases" / case,
                    ["geometry.tank_size=[0.8,0.8,0.3]", "geometry.water_size=[0.8,0.8,0.3]"])
    dp, center, radius = cfg.fluid.dp, np.array([0.4, 0.4]), 0.05
    bodies = body_particle_sets(cfg)
    domain = build_flow_domain(
        np.array(cfg.geometry.tank_size), cfg.water_level, dp, cfg.fluid.rho0, 17.0,
        cfg.fluid.gravity, cfg.wall_layers, cfg.axes, cfg.boundaries.lid,
        cfg.buffer_layers * dp, bodies, headroom=0.1)
    p = domain.particles
    tree = cKDTree(p.position[p.kind != FLUID])
    step = 0.05 * dp
    faces = [(-dp, 0.0)] + ([(0.3, 0.3 + dp)] if cfg.boundaries.lid else [])
    for z_lo, z_hi in faces:
        beside = tree.query(_bed_ring(center, radius - dp, radius + 2 * dp, z_lo, z_hi, step))[0]
        far = tree.query(_bed_ring(center, 4 * radius, 4 * radius + 3 * dp, z_lo, z_hi, step))[0]
        assert far.max() == pytest.approx(0.5 * np.sqrt(3.0) * dp, rel=0.01)
        assert beside.max() < 1.01 * far.max(), (beside.max() / dp, far.max() / dp)
    walls = p.position[p.kind == WALL]
    assert np.all(cKDTree(bodies[0].position).query(walls)[0] > 0.51 * dp)
    outer_ring = radius - 0.5 * dp
    assert not np.any(np.hypot(*(walls[:, :2] - center).T) < outer_ring)  # no wall in the core


def test_near_particles_matches_brute_force():
    """The chunked search (each chunk compared only with the particles near its box) finds
    exactly the points that a comparison with every particle finds."""
    from fluid.geometry import _near_particles

    rng = np.random.default_rng(7)
    points = rng.uniform(0.0, 1.0, (3000, 3))
    particles = rng.uniform(0.2, 0.6, (700, 3))
    distance = 0.03
    d2 = np.sum((points[:, None, :] - particles[None, :, :]) ** 2, axis=2)
    expected = d2.min(axis=1) < distance**2
    assert 0 < expected.sum() < len(points)
    np.testing.assert_array_equal(_near_particles(points, particles, distance, chunk=64),
                                  expected)
