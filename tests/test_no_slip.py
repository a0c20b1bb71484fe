"""The no-slip velocity that Adami walls and bodies present to the viscous term: Adami's mirror
(2 v_w − ṽ_w) and its linear extension (walls.no_slip_velocity = 'linear',
:func:`fluid.pairloop.adami_wall_state`), with the wall frames it needs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coupling.config import ConfigError, load_case
from fluid.bodies import cylinder_rings_2d
from fluid.geometry import body_wall_frame, box_wall_frame, build_tank
from fluid.particles import FLUID, WALL
from fluid.simulation import SchemeParameters, Simulation

from .conftest import CASES


def test_box_wall_frame_is_the_boxes_signed_distance():
    """Behind one face the frame is that face's normal and the distance to it; in a corner the
    unit vector to the box's corner and its distance; inside, or above a face's top, none."""
    faces = [(0, 0.0, -1, 1.0), (0, 2.0, 1, 1.0), (1, 0.0, -1, math.inf)]
    points = np.array([[1.0, -0.3], [2.4, 0.5], [-0.3, -0.4], [1.0, 0.5], [2.4, 1.5]])
    normal, depth = box_wall_frame(points, faces)
    np.testing.assert_allclose(depth, [0.3, 0.4, 0.5, 0.0, 0.0])
    np.testing.assert_allclose(normal, [[0.0, 1.0], [-1.0, 0.0], [0.6, 0.8], [0.0, 0.0],
                                        [0.0, 0.0]])


def test_body_wall_frame_puts_each_ring_at_its_depth_below_the_surface():
    """Ring k of a cylinder lies (k + 1/2) dp inside r = R, along the outward normal."""
    centre, radius, dp = np.array([0.3, 0.2]), 0.05, 0.004
    body = cylinder_rings_2d(centre, radius, dp, 4)
    normal, depth = body_wall_frame(body, dp)
    np.testing.assert_allclose(depth, radius - np.linalg.norm(body.position - centre, axis=1),
                               atol=1e-15)
    np.testing.assert_allclose(body.position + depth[:, None] * normal - centre,
                               radius * normal, atol=1e-15)


def _sheared_tank(mode: str, h_over_dp: float = 2.0) -> tuple[Simulation, np.ndarray, float]:
    """A tank at rest but for the shear u_x = a·y over its floor (no gravity), its wall frame
    set from its faces, evaluated once; returns the Simulation, the floor particles away from
    the side walls that see fluid, and a."""
    dp, shear = 0.01, 3.0
    layers = math.ceil(2 * h_over_dp)
    particles = build_tank(np.array([0.4, 0.2]), np.zeros(2), np.array([0.4, 0.2]), dp,
                           1000.0, 10.0, 0.0, layers)
    scheme = SchemeParameters(dp=dp, h=h_over_dp * dp, rho0=1000.0, c0=10.0, gamma=7.0,
                              gravity=(0.0, 0.0), viscosity="laminar", nu=1e-3, no_slip=True,
                              no_slip_velocity=mode)
    sim = Simulation(particles, scheme, np.array([-0.1, -0.1]), np.array([0.5, 0.3]))
    p = sim.particles
    if sim.linear_no_slip:
        faces = [(0, 0.0, -1, 0.2), (0, 0.4, 1, 0.2), (1, 0.0, -1, math.inf)]
        normal, depth = box_wall_frame(p.position, faces)
        normal[p.kind != WALL] = 0.0
        depth[p.kind != WALL] = 0.0
        sim.set_wall_frame(normal, depth)
    fluid = p.kind == FLUID
    p.velocity[fluid, 0] = shear * p.position[fluid, 1]
    sim.evaluate()
    support = 2.0 * scheme.h
    floor = np.flatnonzero((p.kind == WALL) & (p.position[:, 1] < 0.0)
                           & (np.abs(p.position[:, 0] - 0.2) < 0.1)
                           & (-p.position[:, 1] + 0.5 * dp < support - 1e-9))
    return sim, floor, shear


@pytest.mark.parametrize("h_over_dp", [1.3, 2.0])
def test_linear_no_slip_velocity_extends_a_linear_shear_exactly(h_over_dp):
    """Under u_x = a·y (no slip at y = 0) the linear no-slip velocity of every floor particle
    that sees fluid is a·y_w, the profile's own extension, to round-off, at any h/dp. Adami's
    2·0 − ṽ_w is −a times the Shepard mean's height instead: too much in the first layer
    (measured 1.08 times a·y_w at h = 1.3 dp, 1.58 at 2 dp) and too little deeper; the
    deepest layer that sees fluid sees only the first fluid row, at dp/2, so there it is
    (dp/2)/d_w of the exact value (1/3 at h = 1.3 dp, 1/5 at 2 dp)."""
    sim, floor, shear = _sheared_tank("linear", h_over_dp)
    exact = shear * sim.particles.position[floor, 1]
    np.testing.assert_allclose(sim.velocity_viscous[floor, 0], exact, rtol=1e-9)
    np.testing.assert_allclose(sim.velocity_viscous[floor, 1], 0.0, atol=1e-12)
    adami, floor_a, _ = _sheared_tank("adami", h_over_dp)
    assert np.array_equal(floor, floor_a)
    ratio = adami.velocity_viscous[floor, 0] / exact
    depth = -sim.particles.position[floor, 1]
    first, deepest = depth == depth.min(), depth == depth.max()
    assert np.all(ratio[first] > 1.05), ratio[first]
    np.testing.assert_allclose(ratio[deepest], 0.005 / depth[deepest], rtol=1e-9)


def test_linear_no_slip_velocity_survives_reorder_and_checkpoint():
    """The frame is per particle: it is permuted with the particles and written to the
    checkpoint, so a restored run gives the same no-slip velocities; a checkpoint of a run
    with Adami's velocity cannot continue as a linear one."""
    sim, floor, _ = _sheared_tank("linear")
    before = dict(zip(sim.particles.ident[floor], sim.velocity_viscous[floor, 0], strict=True))
    sim.reorder()
    arrays, attrs, extra = sim.checkpoint_state()
    restored, _, _ = _sheared_tank("linear")
    restored.restore_state(arrays, attrs, extra)
    restored.evaluate()
    p = restored.particles
    again = {i: v for i, v in zip(p.ident, restored.velocity_viscous[:, 0], strict=True)
             if i in before}
    assert again == pytest.approx(before, rel=1e-12)
    adami, _, _ = _sheared_tank("adami")
    with pytest.raises(ValueError, match="no_slip_velocity = 'linear'"):
        restored.restore_state(*adami.checkpoint_state())


def test_the_wall_frame_is_checked():
    sim, _, _ = _sheared_tank("linear")
    n = sim.particles.count
    with pytest.raises(ValueError, match="shapes"):
        sim.set_wall_frame(np.zeros((n, 3)), np.zeros(n))
    with pytest.raises(ValueError, match="unit vector"):
        sim.set_wall_frame(np.zeros((n, 2)), np.full(n, 0.01))
    adami, _, _ = _sheared_tank("adami")
    with pytest.raises(ValueError, match="no_slip_velocity='linear'"):
        adami.set_wall_frame(np.zeros((n, 2)), np.zeros(n))


def test_linear_no_slip_velocity_needs_adami_walls():
    with pytest.raises(ConfigError) as info:
        load_case(CASES / "dfg-2d-1", ["walls.type=dbc", "walls.no_slip_velocity=linear"])
    text = str(info.value)
    assert "'walls.no_slip_velocity'" in text and "'linear'" in text and "'dbc'" in text
    with pytest.raises(ConfigError) as info:
        load_case(CASES / "dfg-2d-1", ["walls.no_slip_velocity=quadratic"])
    assert "'quadratic'" in str(info.value) and "linear" in str(info.value)


def test_a_case_with_the_linear_no_slip_velocity_frames_its_walls_and_body():
    """Built from a case: the channel walls' frames point into the channel, the body's out of
    the cylinder, and the fluid and buffers have none."""
    from coupling.runner import build_simulation

    cfg = load_case(CASES / "dfg-2d-1", ["fluid.dp=0.02", "walls.no_slip_velocity=linear",
                                         "output.snapshots=false"])
    sim = build_simulation(cfg)
    p = sim.particles
    walls = p.kind == WALL
    below = walls & (p.position[:, 1] < 0.0)
    above = walls & (p.position[:, 1] > 0.41)
    assert below.any() and above.any()
    np.testing.assert_allclose(sim.wall_normal[below], [[0.0, 1.0]] * int(below.sum()))
    np.testing.assert_allclose(sim.wall_depth[below], -p.position[below, 1])
    np.testing.assert_allclose(sim.wall_normal[above], [[0.0, -1.0]] * int(above.sum()))
    members = sim.body_members(0)
    centre = np.array(cfg.bodies[0][1].center)
    radial = p.position[members] - centre
    r = np.linalg.norm(radial, axis=1)
    np.testing.assert_allclose(sim.wall_normal[members], radial / r[:, None], atol=1e-12)
    np.testing.assert_allclose(sim.wall_depth[members], 0.05 - r, atol=1e-12)
    assert not np.any(sim.wall_depth[p.kind == FLUID])


def fitted_ring_simulation(per_d: int, h_over_dp: float = 2.0, **scheme: object
                           ) -> tuple[Simulation, int]:
    """A cylinder (D = 0.1 m at (0.2, 0.2), D/dp = per_d, rings of
    :func:`fluid.bodies.cylinder_rings_2d`) in fluid particles on body-fitted rings at
    r = R + (k + ½) dp, each ring turned by half its spacing from the last, as the body's are:
    a layout with no gap at the surface. The fluid comes first (its count is returned), at
    rest at ρ0 = 1000; ``scheme`` overrides the SchemeParameters (Wendland C2, c0 = 10 m/s,
    laminar ν = 1e-3). With the linear no-slip velocity the body's wall frames are set."""
    from fluid.particles import BODY, Particles

    dp, radius, centre = 0.1 / per_d, 0.05, np.array([0.2, 0.2])
    body = cylinder_rings_2d(centre, radius, dp, math.ceil(2 * h_over_dp))
    rings, phase = [], 0.0
    for k in range(math.ceil(2 * h_over_dp) + 4):
        r_k = radius + (k + 0.5) * dp
        n_k = round(2 * math.pi * r_k / dp)
        phase += math.pi / n_k
        theta = phase + 2 * math.pi * np.arange(n_k) / n_k
        rings.append(centre + r_k * np.stack([np.cos(theta), np.sin(theta)], axis=1))
    fluid = np.concatenate(rings)
    n_f, n = len(fluid), len(fluid) + len(body)
    particles = Particles(
        position=np.concatenate([fluid, body.position]), velocity=np.zeros((n, 2)),
        density=np.full(n, 1000.0), pressure=np.zeros(n), mass=np.full(n, 1000.0 * dp * dp),
        kind=np.concatenate([np.full(n_f, FLUID), np.full(len(body), BODY)]).astype(np.int8),
        body_id=np.concatenate([np.full(n_f, -1), np.zeros(len(body))]).astype(np.int32))
    parameters = {"dp": dp, "h": h_over_dp * dp, "rho0": 1000.0, "c0": 10.0, "gamma": 7.0,
                  "gravity": (0.0, 0.0), "kernel": "wendland_c2", "viscosity": "laminar",
                  "nu": 1e-3, **scheme}
    sim = Simulation(particles, SchemeParameters(**parameters), centre - 0.15, centre + 0.15)
    if sim.linear_no_slip:
        normal, depth = np.zeros((n, 2)), np.zeros(n)
        normal[n_f:], depth[n_f:] = body_wall_frame(body, dp)
        sim.set_wall_frame(normal, depth)
    return sim, n_f


def ring_shear_ratios(per_d: int, mode: str, h_over_dp: float = 2.0) -> tuple[float, float]:
    """The cylinder of :func:`fitted_ring_simulation` at rest in the sheared ring
    u_θ = a (r − R) of its fluid rings. Returns (the viscous torque about the axis with the
    forces at the body particles, R times the sum of their tangential viscous forces), each
    over the exact 2π R² μ a per unit length. The second is the wall shear force itself; the
    first also carries the body particles' arms, which are shorter than R."""
    from fluid.forces import BodyForces

    radius, shear, centre = 0.05, 4.0, np.array([0.2, 0.2])
    sim, n_f = fitted_ring_simulation(per_d, h_over_dp, no_slip_velocity=mode)
    d = sim.particles.position[:n_f] - centre
    r = np.hypot(d[:, 0], d[:, 1])
    speed = shear * (r - radius)
    sim.particles.velocity[:n_f] = np.stack([-speed * d[:, 1] / r, speed * d[:, 0] / r], 1)
    sim.start()
    members, _, viscous = BodyForces(sim, [tuple(centre)]).particle_forces(0)
    arm = sim.particles.position[members] - centre
    moment = arm[:, 0] * viscous[:, 1] - arm[:, 1] * viscous[:, 0]
    exact = 2 * math.pi * radius**2 * 1.0 * shear  # μ = ρ ν = 1 Pa s
    return (float(moment.sum()) / exact,
            radius * float(np.sum(moment / np.linalg.norm(arm, axis=1))) / exact)


# Measured with ring_shear_ratios (Wendland C2, h = 2 dp), (torque, shear force) over the exact
# value, at D/20, D/40, D/80: Adami's (0.9093, 0.9747), (0.9405, 0.9735), (0.9501, 0.9666);
# linear (0.9348, 1.0207), (0.9628, 1.0055), (0.9715, 0.9927).


@pytest.mark.parametrize("per_d", [40, 80])
def test_with_a_fitted_layout_the_linear_no_slip_velocity_gives_the_wall_shear(per_d):
    """The static wall-shear check's target (within 3 % of the exact value at D/40), on a
    layout with no gap at the surface: the linear no-slip velocity's shear force meets it at
    D/40 and D/80 (measured 1.0055 and 0.9927), and misses it by less than Adami's (0.9735,
    0.9666: about 3 % low at every D/dp, the error of the mirror itself)."""
    _, linear = ring_shear_ratios(per_d, "linear")
    _, adami = ring_shear_ratios(per_d, "adami")
    assert linear == pytest.approx(1.0, abs=0.03)
    assert abs(linear - 1.0) < abs(adami - 1.0)


def test_constant_wall_volume_config_errors(tmp_path):
    """walls.constant_volume needs Adami walls and one-sided bodies: each refusal names the
    key, the value and what is allowed."""
    with pytest.raises(ConfigError, match=r"walls.constant_volume.*walls.type = 'dbc'"):
        load_case(CASES / "dfg-2d-1", ["walls.constant_volume=true", "walls.type=dbc"])
    with pytest.raises(ConfigError, match=r"walls.constant_volume.*\['flag'\] are two-sided"):
        load_case(CASES / "turek-hron-fsi1", ["walls.constant_volume=true",
                                              "bodies.flag.two_sided=true"])
    cfg = load_case(CASES / "dfg-2d-1", ["walls.constant_volume=true"])
    assert cfg.walls.constant_volume
    with pytest.raises(ValueError, match="constant_wall_volume needs Adami walls"):
        fitted_ring_simulation(10, walls="dbc", constant_wall_volume=True)


def test_background_force_is_the_background_pressures_pair_sum():
    """BodyForces.background_force: the pressure force with full pressures minus the gauge
    one, which is P_b Σ m_f m_w (1/ρ_f² + 1/ρ_w²) ∇_f W_fw over the body's pairs (computed
    here pair by pair). It vanishes for a body wrapped evenly in fluid and not for one whose
    fluid sits unevenly, and is zero without a background pressure. Given the gauge forces the
    caller has (as the body-surface snapshot does), it is the same to the bit."""
    from scipy.spatial import cKDTree

    from fluid.forces import BodyForces
    from fluid.kernels import wendland_c2_dw_dr, wendland_c2_normalisation

    sim, n_f = fitted_ring_simulation(10, background_pressure=100.0)
    sim.start()
    even = BodyForces(sim, [(0.2, 0.2)]).background_force(0)
    assert np.abs(even).max() < 1e-6 * 100.0 * 0.1  # of P_b D, the force on a half
    sim, n_f = fitted_ring_simulation(10, background_pressure=100.0)
    p = sim.particles
    p.position[:n_f] += np.random.default_rng(3).uniform(-0.2, 0.2, (n_f, 2)) * 0.01
    sim.start()
    got = BodyForces(sim, [(0.2, 0.2)]).background_force(0)
    h, body = sim.scheme.h, np.flatnonzero(p.kind != FLUID)
    alpha = wendland_c2_normalisation(h, 2)
    tree, expected = cKDTree(p.position[:n_f]), np.zeros(2)
    for w in body:
        for f in tree.query_ball_point(p.position[w], 2 * h):
            d = p.position[f] - p.position[w]
            r = np.linalg.norm(d)
            expected += (p.mass[f] * p.mass[w] * 100.0
                         * (1 / p.density[f]**2 + 1 / p.density[w]**2)
                         * wendland_c2_dw_dr(r / h, h, alpha) * d / r)
    assert np.abs(expected).max() > 1e-3
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    forces = BodyForces(sim, [(0.2, 0.2)])
    _, gauge, _ = forces.particle_forces(0)
    np.testing.assert_array_equal(forces.background_force(0, gauge), got)
    sim, _ = fitted_ring_simulation(10)
    sim.start()
    np.testing.assert_array_equal(BodyForces(sim, [(0.2, 0.2)]).background_force(0), 0.0)
