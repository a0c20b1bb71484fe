"""Each equation against an analytic value; the pair loop against analytic fields."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from fluid.equations import (
    artificial_viscosity,
    density_diffusion,
    hydrostatic_density,
    hydrostatic_density_difference,
    laminar_viscosity_factor,
    sound_speed,
    stable_time_step,
    tait_coefficient,
    tait_density,
    tait_pressure,
)
from fluid.geometry import build_tank
from fluid.simulation import SchemeParameters, Simulation


@njit
def _eos(rho, rho0, b, gamma):
    return tait_pressure(rho, rho0, b, gamma), tait_density(tait_pressure(rho, rho0, b, gamma),
                                                            rho0, b, gamma)


def test_tait_round_trip_and_values():
    b = tait_coefficient(20.0, 1000.0, 7.0)
    assert b == pytest.approx(20.0**2 * 1000.0 / 7.0)
    p, rho = _eos(1010.0, 1000.0, b, 7.0)
    assert p == pytest.approx(b * (1.01**7 - 1.0))
    assert rho == pytest.approx(1010.0, rel=1e-12)
    assert sound_speed(1010.0, 1000.0, 20.0, 7.0) == pytest.approx(
        20.0 * 1.01**3)


def test_artificial_viscosity():
    h, c, rho, alpha = 0.01, 20.0, 1000.0, 0.1
    # Approaching pair: v·x < 0.
    vdotx, r2 = -0.02 * 0.008, 0.008**2
    mu = h * vdotx / (r2 + 0.01 * h * h)
    expected = -alpha * c * mu / rho
    f = artificial_viscosity
    assert f(vdotx, mu, c, rho, alpha) == pytest.approx(expected)
    assert f(-vdotx, -mu, c, rho, alpha) == 0.0  # receding pair: no viscosity


def test_laminar_viscosity_factor():
    value = laminar_viscosity_factor(-2.0, 1e-4, 0.01, 1000.0, 1000.0, 0.1, 1e-6)
    assert value == pytest.approx(0.1 * 1e-6 * 2000.0 * -2.0 / (1e6 * (1e-4 + 1e-6)))


def test_hydrostatic_density_difference_matches_tait():
    """ρ^H_ba is the Tait density excess at depth z_ab below a free surface (Fourtakas 2019,
    eq. 8): exact for a at the surface. For a deeper a it is a linearisation about zero
    pressure, off from the exact pair difference by 1 − (1 + P_a/B)^{1/γ − 1}."""
    rho0, g, c0 = 1000.0, 9.81, 30.0
    b = tait_coefficient(c0, rho0, 7.0)
    value = hydrostatic_density_difference(-g * 0.01, rho0, b, 7.0)
    assert value == pytest.approx(float(hydrostatic_density(0.01, rho0, g, b)) - rho0,
                                  rel=1e-12)
    depth_a = 0.5
    exact = float(hydrostatic_density(depth_a + 0.01, rho0, g, b)
                  - hydrostatic_density(depth_a, rho0, g, b))
    linearisation = 1.0 - (1.0 + rho0 * g * depth_a / b) ** (1.0 / 7.0 - 1.0)
    assert value * (1.0 - linearisation) == pytest.approx(exact, rel=1e-3)


def test_density_diffusion_sign():
    """Diffusion raises ρ_a when its neighbour is denser (x·∇W < 0)."""
    value = density_diffusion(5.0, -1.0, 1.0 / 1e-4, 0.01, 20.0, 0.1, 1e-6)
    assert value == pytest.approx(-2.0 * 0.1 * 0.01 * 20.0 * 5.0 * -1.0 * 1e-6 / 1e-4)
    assert value > 0.0


def test_time_step_criteria():
    dt = stable_time_step(h=0.01, c0=20.0, max_acceleration=9.81, max_mu=1.0, nu=1e-6, cfl=0.2,
                          laminar=False)
    assert dt == pytest.approx(0.2 * min(math.sqrt(0.01 / 9.81), 0.01 / 21.0))
    dt_visc = stable_time_step(0.01, 20.0, 9.81, 0.0, nu=1.0, cfl=0.2, laminar=True)
    assert dt_visc == pytest.approx(0.125 * 1e-4)


def _tank(diffusion: str, walls: str = "adami") -> Simulation:
    dp, height, g = 0.02, 0.4, 9.81
    c0 = 10 * math.sqrt(g * height)
    particles = build_tank(np.array([0.6, 0.5]), np.zeros(2), np.array([0.6, height]), dp,
                           1000.0, c0, g, 3)
    scheme = SchemeParameters(dp=dp, h=1.3 * dp, rho0=1000.0, c0=c0, gamma=7.0,
                              gravity=(0.0, -g), density_diffusion=diffusion, walls=walls)
    return Simulation(particles, scheme, np.array([-0.1, -0.1]), np.array([0.7, 0.8]))


def test_fourtakas_diffusion_removes_the_hydrostatic_part():
    """At hydrostatic rest the Fourtakas term is an order of magnitude below Molteni's, in the
    bulk and next to the floor: the reason it is the default. (Measured ratios: 0.03–0.10 in
    the bulk, growing with depth like the linearisation error of ρ^H; 0.06 by the floor.)"""
    rates = {}
    for name in ("none", "molteni", "fourtakas"):
        sim = _tank(name)
        sim.evaluate()
        p = sim.particles
        column = (p.kind == 0) & (np.abs(p.position[:, 0] - 0.31) < 0.011)
        order = np.argsort(p.position[column, 1])
        rates[name] = sim.rates.density_rate[column][order]
    assert np.all(rates["none"] == 0.0)
    bulk = slice(2, -2)
    ratio = np.abs(rates["fourtakas"][bulk]) / np.abs(rates["molteni"][bulk])
    assert ratio.max() < 0.15
    assert abs(rates["fourtakas"][0]) < 0.1 * abs(rates["molteni"][0])


def test_hydrostatic_tank_accelerations_balance_gravity():
    """In the bulk of a tank at hydrostatic rest, −∇P/ρ + g ≈ 0 (within 2 % of g)."""
    sim = _tank("fourtakas")
    sim.evaluate()
    p = sim.particles
    bulk = (p.kind == 0) & (p.position[:, 1] > 0.08) & (p.position[:, 1] < 0.3)
    assert np.abs(sim.rates.acceleration[bulk]).max() < 0.02 * 9.81
    # Near the floor the Adami wall pressure holds the water up as well.
    floor = (p.kind == 0) & (p.position[:, 1] < 0.04)
    assert np.abs(sim.rates.acceleration[floor, 1]).max() < 0.1 * 9.81


@pytest.mark.parametrize("x", [-0.05, -1e-3, -1e-5, 1e-5, 1e-3, 0.049, 0.2])
def test_hydrostatic_density_difference_series_matches_power(x):
    rho0, b = 1000.0, 5.0e4
    gdotx = -x * b / rho0
    exact = rho0 * ((1.0 + x) ** (1.0 / 7.0) - 1.0)
    assert hydrostatic_density_difference(gdotx, rho0, b, 7.0) == pytest.approx(exact, rel=2e-6)
