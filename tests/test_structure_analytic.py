"""Beam references, time-scheme parameters and analytic loads (pure numpy, no dolfinx)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from structure import analytic, loads
from structure.time_schemes import scheme_parameters


def hermite_cantilever(bending_stiffness, length, mass_per_length, elements=100):
    """Independent Euler-Bernoulli reference: cubic Hermite beam elements, clamped at x = 0."""
    h = length / elements
    ke = bending_stiffness / h**3 * np.array([[12, 6 * h, -12, 6 * h],
                                              [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                              [-12, -6 * h, 12, -6 * h],
                                              [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    me = h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                             [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    size = 2 * (elements + 1)
    K, M = np.zeros((size, size)), np.zeros((size, size))
    for e in range(elements):
        block = slice(2 * e, 2 * e + 4)
        K[block, block] += ke
        M[block, block] += mass_per_length((e + 0.5) * h) * me
    K, M = K[2:, 2:], M[2:, 2:]
    inverse = np.linalg.inv(np.linalg.cholesky(M))
    return np.sqrt(np.linalg.eigvalsh(inverse @ K @ inverse.T)) / (2 * math.pi)


def test_cowper_kappa():
    solid = analytic.CircularSection(0.5)
    assert solid.shear_coefficient(0.3) == pytest.approx(6 * 1.3 / (7 + 1.8))
    assert solid.shear_coefficient(0.3) == pytest.approx(0.8864, abs=1e-4)
    # Thin-walled tube limit of Cowper's hollow-circle formula: 2(1 + nu)/(4 + 3 nu).
    thin = analytic.CircularSection(1.0, 0.999999)
    assert thin.shear_coefficient(0.3) == pytest.approx(2 * 1.3 / (4 + 0.9), rel=1e-5)
    tube = analytic.CircularSection.from_wall(0.5, 0.05)
    assert tube.inner_diameter == pytest.approx(0.4)
    assert tube.second_moment == pytest.approx(math.pi * (0.5**4 - 0.4**4) / 64)


def test_influence_integral_matches_closed_forms():
    beam = analytic.Cantilever(3e10, 0.2, 5.0, analytic.CircularSection(0.5))
    uniform = beam.deflection([5.0], lambda s: np.full_like(s, 1e4))[0]
    assert uniform == pytest.approx(sum(beam.tip_deflection_uniform(1e4)), rel=1e-12)
    tip = beam.deflection([5.0], tip_force=1e4)[0]
    assert tip == pytest.approx(sum(beam.tip_deflection_point(1e4)), rel=1e-12)
    # Partial uniform load on [0, a]: q a^3 (4L - a) / (24 EI) + q a^2 / (2 kGA).
    a, q, L = 3.0, 1e4, 5.0
    partial = beam.deflection([L], lambda s: np.where(s <= a, q, 0.0), breakpoints=(a,))[0]
    expected = q * a**3 * (4 * L - a) / (24 * beam.bending_stiffness) + \
        q * a**2 / (2 * beam.shear_stiffness)
    assert partial == pytest.approx(expected, rel=1e-10)


def test_first_frequency_formula_and_hermite_reference():
    beam = analytic.Cantilever(2.1e11, 0.3, 4.0, analytic.CircularSection(0.3))
    mass = 7850 * beam.section.area
    hermite = hermite_cantilever(beam.bending_stiffness, 4.0, lambda x: mass)
    # 100 cubic Hermite elements are converged to about 1e-7 (error ~ h^4) for these modes.
    assert beam.frequency(mass) == pytest.approx(hermite[0], rel=1e-5)
    assert beam.frequency(mass, 2) == pytest.approx(hermite[1], rel=1e-5)


@pytest.mark.parametrize("split", [0.8, 2.0, 3.5])
def test_two_mass_frequency_against_hermite(split):
    beam = analytic.Cantilever(3e10, 0.2, 5.0, analytic.CircularSection(0.5))
    structural = 2500 * beam.section.area
    wet = structural + analytic.added_mass_per_length(1000, 1.0, 0.5)
    exact = beam.frequency_two_mass(wet, structural, split)
    hermite = hermite_cantilever(beam.bending_stiffness, 5.0,
                                 lambda x: wet if x < split else structural)
    # The splits lie on element boundaries (h = L/100), so the Hermite reference keeps its
    # h^4 convergence: about 2e-7 here.
    assert exact == pytest.approx(hermite[0], rel=1e-5)
    assert beam.frequency(wet) < exact < beam.frequency(structural)


def test_step_response_peak_ratio():
    # One mode alone gives exactly 2; the beam's higher modes move it by about 1 %.
    assert analytic.step_response_peak_ratio("uniform", num_modes=1) == pytest.approx(2.0)
    assert analytic.step_response_peak_ratio("uniform") == pytest.approx(2.0253, abs=1e-3)


def test_scheme_parameters():
    newmark = scheme_parameters("newmark")
    assert (newmark.alpha_m, newmark.alpha_f, newmark.gamma, newmark.beta) == (0, 0, 0.5, 0.25)
    limit = scheme_parameters("generalized_alpha", 1.0)
    assert limit.gamma == pytest.approx(0.5) and limit.beta == pytest.approx(0.25)
    p = scheme_parameters("generalized_alpha", 0.8)
    assert p.alpha_m == pytest.approx(0.6 / 1.8) and p.alpha_f == pytest.approx(0.8 / 1.8)
    assert p.gamma == pytest.approx(0.5 - p.alpha_m + p.alpha_f)
    with pytest.raises(ValueError, match="unknown time scheme"):
        scheme_parameters("euler")


def _circle(n=20000, radius=0.25, height=1.0):
    theta = (np.arange(n) + 0.5) * 2 * math.pi / n
    normals = np.column_stack([np.cos(theta), np.sin(theta), np.zeros(n)])
    z = np.full(n, height)
    points = np.column_stack([radius * normals[:, :2], z])
    return points, normals, 2 * math.pi * radius / n


def test_half_surface_pressure_resultant_is_p_times_diameter():
    points, normals, arc = _circle()
    traction = loads.half_surface_pressure(points, normals, 1000.0, [1, 0, 0])
    force = traction.sum(axis=0) * arc
    np.testing.assert_allclose(force, [1000.0 * 0.5, 0, 0], rtol=1e-6, atol=1e-6)


def test_hydrostatic_pressure_profile():
    points, normals, _ = _circle(height=0.4)
    traction = loads.hydrostatic_pressure(points, normals, [1, 0, 0], 1000.0, 9.81, 1.0,
                                          [0, 0, 0], [0, 0, 1])
    facing = normals[:, 0] < 0
    np.testing.assert_allclose(np.linalg.norm(traction[facing], axis=1), 1000 * 9.81 * 0.6)
    assert np.all(traction[~facing] == 0.0)


def test_wave_number_check_value():
    # references/README.md section 3: T = 2 s, d = 1 m give k = 1.2047 1/m.
    assert loads.wave_number(2.0, 1.0) == pytest.approx(1.2047, abs=1e-4)


def test_morison_line_load():
    s = np.array([0.0, 0.5, 1.0, 1.5])
    current = loads.morison_line_load(s, diameter=0.2, depth=1.0, water_density=1000.0,
                                      drag_coefficient=1.2, inertia_coefficient=2.0,
                                      current_velocity=0.5)
    np.testing.assert_allclose(current, [0.5 * 1000 * 1.2 * 0.2 * 0.25] * 3 + [0.0])
    inertia = loads.morison_line_load(s[:3], diameter=0.2, depth=1.0, water_density=1000.0,
                                      drag_coefficient=0.0, inertia_coefficient=2.0,
                                      wave_height=0.1, wave_period=2.0, phase=math.pi / 2)
    k = loads.wave_number(2.0, 1.0)
    expected = 1000 * 2.0 * math.pi * 0.04 / 4 * 2 * math.pi**2 * 0.1 / 4 * \
        np.cosh(k * s[:3]) / math.sinh(k)
    np.testing.assert_allclose(inertia, expected, rtol=1e-12)


def test_time_factor():
    assert loads.time_factor("step", 0.0) == 1.0
    assert loads.time_factor("ramp", 0.5, ramp_time=2.0) == 0.25
    assert loads.time_factor("ramp", 5.0, ramp_time=2.0) == 1.0
    assert loads.time_factor("sine", 0.25, frequency=1.0) == pytest.approx(1.0)
