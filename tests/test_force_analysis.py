"""Force post-processing: coefficients, lift statistics, spectra, start-up Poiseuille series."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from coupling.force_analysis import (
    analysis_window,
    blockage_corrected,
    body_metrics,
    crossing_strouhal,
    dominant_frequency,
    first_order_limit,
    force_coefficient,
    lift_statistics,
    mean_crossing_periods,
    poiseuille_startup_velocity,
    relative_l2_error,
    richardson_extrapolation,
    solid_blockage,
    strouhal_number,
    wake_blockage,
    wake_buoyancy_drag,
    window_mean_uncertainty,
)

BODY_METRIC_KEYS = {
    "cd_mean", "cl_mean", "cl_rms", "cl_amplitude", "strouhal", "analysis_window_s",
    "cd_rms", "shedding_frequency_hz", "spectrum_peak_quality", "fx_mean_n", "fy_mean_n",
    "fy_amplitude_n",
    "cl_rms_raw", "cl_amplitude_raw", "lowpass_strouhal",
    "strouhal_zero_crossing", "strouhal_standard_error", "shedding_cycles",
}


def _nonuniform_times(t_end: float, n: int, seed: int = 0) -> np.ndarray:
    """Sorted times on [0, t_end] with ±40 % jitter of the mean step, ends included."""
    rng = np.random.default_rng(seed)
    base = np.linspace(0.0, t_end, n)
    step = t_end / (n - 1)
    jitter = rng.uniform(-0.4, 0.4, n) * step
    jitter[[0, -1]] = 0.0
    return np.sort(base + jitter)


def test_force_coefficient_of_known_force():
    # ½·1000·0.5²·0.2 = 25 N per unit coefficient.
    assert force_coefficient(50.0, rho=1000.0, speed=0.5, area=0.2) == pytest.approx(2.0)
    cd = force_coefficient(np.array([0.0, 25.0, -12.5]), 1000.0, 0.5, 0.2)
    np.testing.assert_allclose(cd, [0.0, 1.0, -0.5], rtol=1e-14)
    with pytest.raises(ValueError):
        force_coefficient(1.0, rho=1000.0, speed=0.0, area=1.0)


def test_default_window_is_last_half():
    t = np.linspace(2.0, 12.0, 101)
    assert analysis_window(t, None) == pytest.approx((7.0, 12.0))


def test_explicit_window_is_clipped_to_data():
    t = np.linspace(0.0, 10.0, 101)
    assert analysis_window(t, (4.0, 6.0)) == pytest.approx((4.0, 6.0))
    assert analysis_window(t, [-5.0, 3.0]) == pytest.approx((0.0, 3.0))
    assert analysis_window(t, (8.0, 50.0)) == pytest.approx((8.0, 10.0))


@pytest.mark.parametrize("window", [(5.0, 5.0), (6.0, 4.0), (1.0, 2.0, 3.0), "ab"])
def test_bad_window_raises(window):
    with pytest.raises(ValueError):
        analysis_window(np.linspace(0.0, 10.0, 101), window)


def test_window_with_too_few_samples_raises():
    t = np.linspace(0.0, 10.0, 101)  # 0.1 s step
    with pytest.raises(ValueError, match="samples"):
        analysis_window(t, (1.0, 1.65))  # 7 samples
    analysis_window(t, (1.0, 1.75))  # 8 samples is enough
    with pytest.raises(ValueError, match="samples"):
        analysis_window(np.linspace(0.0, 1.0, 10), None)  # last half holds 5
    with pytest.raises(ValueError, match="samples"):
        analysis_window(t, (20.0, 30.0))  # entirely past the data


def test_lift_statistics_of_offset_sine():
    A, c, f = 1.2, 0.3, 2.0
    t = np.linspace(0.0, 20.0, 200001)  # last half: 20 whole periods
    cl = A * np.sin(2.0 * np.pi * f * t) + c
    stats = lift_statistics(t, cl, None)
    assert stats["cl_mean"] == pytest.approx(c, rel=1e-3)
    assert stats["cl_rms"] == pytest.approx(A / math.sqrt(2.0), rel=1e-3)
    assert stats["cl_amplitude"] == pytest.approx(A, rel=1e-3)


def test_lift_statistics_respects_window():
    t = np.linspace(0.0, 10.0, 10001)
    cl = np.where(t < 5.0, 10.0, 1.0)  # a transient then a constant
    stats = lift_statistics(t, cl, (6.0, 10.0))
    assert stats == pytest.approx({"cl_mean": 1.0, "cl_rms": 0.0, "cl_amplitude": 0.0})


def test_dominant_frequency_of_noisy_nonuniform_sine():
    f = 1.7
    t = _nonuniform_times(40.0, 4001)
    rng = np.random.default_rng(1)
    signal = 0.8 * np.sin(2.0 * np.pi * f * t + 0.4) + 0.5 + 0.2 * rng.standard_normal(t.size)
    f_peak, quality = dominant_frequency(t, signal, None)
    assert f_peak == pytest.approx(f, rel=5e-3)
    assert quality > 100.0


def test_dominant_frequency_refines_between_bins():
    # Window: 4001 samples 5 ms apart, padded to 32768 points, so bins are 1/163.84 Hz apart.
    # f sits halfway between bins 133 and 134: the nearest bin alone is 0.37 % off, an
    # unpadded spectrum is coarser still, so 1e-4 needs both the padding and the refinement.
    f = 133.5 / (32768 * 0.005)
    t = np.linspace(0.0, 40.0, 8001)
    f_peak, _ = dominant_frequency(t, np.cos(2.0 * np.pi * f * t), None)
    assert f_peak == pytest.approx(f, rel=1e-4)


def test_noise_has_low_quality():
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 40.0, 4001)
    _, q_noise = dominant_frequency(t, rng.standard_normal(t.size), None)
    _, q_sine = dominant_frequency(t, np.sin(2.0 * np.pi * 1.3 * t), None)
    assert q_sine > 100.0 * q_noise


def test_dominant_frequency_of_constant_is_nan():
    t = np.linspace(0.0, 10.0, 101)
    f_peak, quality = dominant_frequency(t, np.full_like(t, 3.0), None)
    assert math.isnan(f_peak) and math.isnan(quality)


def test_strouhal_number():
    assert strouhal_number(2.0, diameter=0.1, speed=1.0) == pytest.approx(0.2)
    assert strouhal_number(0.33, diameter=0.02, speed=0.03) == pytest.approx(0.22)


#: a periodic row of line sources or doublets: 20,000 images each side of the body
IMAGES = np.arange(1, 20001)


def test_solid_blockage_is_the_images_velocity_at_the_centre():
    """The periodic row of doublets μ/(z − i n H) sums to μ (π/H) coth(π z/H); less the body's
    own μ/z, its derivative at z → 0 is the images' u − i v (a central difference here, on
    the closed form, so Σ 1/n² = π²/6 is not assumed)."""
    speed, diameter, width = 1.0, 0.1, 2.0
    mu = speed * (diameter / 2) ** 2

    def images(z: complex) -> complex:
        return mu * (math.pi / width) / np.tanh(math.pi * z / width) - mu / z

    h = 1e-4
    velocity = (images(h) - images(-h)) / (2 * h)
    assert velocity.imag == pytest.approx(0.0, abs=1e-12)
    assert solid_blockage(diameter / width) == pytest.approx(velocity.real / speed, rel=1e-6)
    # and by brute force over the first 20,000 images each side (the tail is 2 μ/(N H²))
    direct = 2 * mu * np.sum(1.0 / (IMAGES * width) ** 2) + 2 * mu / (20000.5 * width ** 2)
    assert solid_blockage(diameter / width) == pytest.approx(direct / speed, rel=1e-6)


def _row_of_sources_u(x: float, flux: float, width: float, with_body: bool) -> float:
    """u on the axis at x of sources Q at z = i n H (n = ±1..±20000, and n = 0 if with_body),
    plus the truncated tail's (Q/2π) 2x/(N H²)."""
    n = np.concatenate([-IMAGES[::-1], [0], IMAGES]) if with_body else np.concatenate(
        [-IMAGES[::-1], IMAGES])
    tail = flux / (2 * math.pi) * 2 * x / ((IMAGES[-1] + 0.5) * width ** 2)
    return float(np.sum(flux / (2 * math.pi) / (x - 1j * n * width)).real) + tail


def test_wake_blockage_is_the_speed_the_images_add_against_the_upstream():
    """Wake source Q = F/(ρU) = C_D U D/2 and its images H apart: the speed at the body (the
    images' u, zero by symmetry) less the far-upstream speed (x = -5 H, all sources), over U,
    is what holding the upstream at U adds at the body."""
    rho, speed, diameter, width, cd = 1000.0, 1.0, 0.1, 2.0, 1.3
    drag = cd * 0.5 * rho * speed ** 2 * diameter
    flux = drag / (rho * speed)
    at_body = _row_of_sources_u(0.0, flux, width, with_body=False)
    upstream = _row_of_sources_u(-5 * width, flux, width, with_body=True)
    assert at_body == pytest.approx(0.0, abs=1e-15)
    assert upstream == pytest.approx(-flux / (2 * width), rel=1e-6)
    assert wake_blockage(cd, diameter / width) == pytest.approx((at_body - upstream) / speed,
                                                                rel=1e-6)


def test_wake_buoyancy_drag_is_the_images_gradient_on_the_body_and_its_added_mass():
    """du/dx of the wake source's images at the body (central difference of the brute-force
    sum), times ρ U and the circle's volume plus added mass 2 π a² (Taylor 1928), over ρ U² a."""
    rho, speed, diameter, width, cd = 1000.0, 1.0, 0.1, 2.0, 1.3
    a = diameter / 2
    flux = cd * speed * a
    h = 1e-3
    gradient = (_row_of_sources_u(h, flux, width, False)
                - _row_of_sources_u(-h, flux, width, False)) / (2 * h)
    force = 2 * math.pi * a ** 2 * rho * speed * gradient
    assert wake_buoyancy_drag(cd, diameter / width) == pytest.approx(
        force / (rho * speed ** 2 * a), rel=1e-4)


def test_blockage_corrected_coefficients():
    """At β = 0 nothing changes. At β = 5 %, a cylinder shedding at f with forces F at the
    stream U_c = U (1 + ε) gives, on U, the coefficients that the correction takes back to U_c."""
    assert blockage_corrected(1.3, 0.57, 0.2, 0.0) == {
        "cd_mean": 1.3, "cl_amplitude": 0.57, "strouhal": 0.2, "epsilon": 0.0, "blockage": 0.0}
    rho, speed, diameter, beta = 1000.0, 1.0, 0.1, 0.05
    cd_u, lift, frequency = 1.3, 30.0, 2.0
    c = blockage_corrected(cd_u, lift / (0.5 * rho * speed ** 2 * diameter),
                           frequency * diameter / speed, beta)
    epsilon = math.pi ** 2 / 12 * beta ** 2 + cd_u * beta / 4
    assert c["epsilon"] == pytest.approx(epsilon, rel=1e-12)
    assert epsilon == pytest.approx(0.018306, abs=1e-6)
    u_c = speed * (1 + epsilon)
    assert c["strouhal"] == pytest.approx(frequency * diameter / u_c, rel=1e-12)
    assert c["cl_amplitude"] == pytest.approx(lift / (0.5 * rho * u_c ** 2 * diameter), rel=1e-12)
    drag = cd_u * 0.5 * rho * speed ** 2 * diameter
    buoyancy = math.pi ** 2 / 12 * beta ** 2 * drag
    assert c["cd_mean"] == pytest.approx((drag - buoyancy) / (0.5 * rho * u_c ** 2 * diameter),
                                         rel=1e-12)
    # to first order, Allen & Vincenti's C_D (1 - 3 ε_s - 2 ε_w): (1 - ε_s)/(1 + ε)² differs
    # from it by 3 ε² + 2 ε_s ε (0.11 %), up to terms of order ε³
    eps_s, eps_w = math.pi ** 2 / 12 * beta ** 2, cd_u * beta / 4
    first_order = cd_u * (1 - 3 * eps_s - 2 * eps_w)
    second = 3 * epsilon ** 2 + 2 * eps_s * epsilon
    assert abs(c["cd_mean"] / first_order - 1 - second) < 10 * epsilon ** 3
    assert math.isnan(blockage_corrected(1.3, math.nan, math.nan, beta)["strouhal"])


def test_body_metrics_of_synthetic_forces():
    rho, U, D = 1000.0, 0.5, 0.1
    area = D  # 2D: forces per unit span
    q_area = 0.5 * rho * U**2 * area
    St, cd0, cd1, cl0, cl1 = 0.2, 1.35, 0.02, 0.05, 0.33
    f = St * U / D  # 1 Hz
    t = np.linspace(0.0, 40.0, 40001)
    fx = q_area * (cd0 + cd1 * np.sin(4.0 * np.pi * f * t))  # drag at twice the lift frequency
    fy = q_area * (cl0 + cl1 * np.sin(2.0 * np.pi * f * t))
    metrics = body_metrics(t, fx, fy, rho, U, area, D, None)

    assert set(metrics) == BODY_METRIC_KEYS
    assert metrics["analysis_window_s"] == pytest.approx([20.0, 40.0])
    assert metrics["cd_mean"] == pytest.approx(cd0, rel=1e-3)
    assert metrics["cd_rms"] == pytest.approx(cd1 / math.sqrt(2.0), rel=1e-3)
    assert metrics["cl_mean"] == pytest.approx(cl0, rel=1e-3)
    assert metrics["cl_rms"] == pytest.approx(cl1 / math.sqrt(2.0), rel=1e-3)
    assert metrics["cl_amplitude"] == pytest.approx(cl1, rel=1e-3)
    assert metrics["shedding_frequency_hz"] == pytest.approx(f, rel=1e-3)
    assert metrics["strouhal"] == pytest.approx(St, rel=1e-3)
    assert metrics["spectrum_peak_quality"] > 1e3
    # upward crossings at 21, ..., 39 s; those at the window's ends, 20 and 40 s, count or
    # not by round-off, since they sit on the last sample
    assert metrics["shedding_cycles"] in (18, 19)
    assert metrics["strouhal_zero_crossing"] == pytest.approx(St, rel=1e-6)
    assert metrics["strouhal_standard_error"] < 1e-6 * St
    assert metrics["fx_mean_n"] == pytest.approx(cd0 * q_area, rel=1e-3)
    assert metrics["fy_mean_n"] == pytest.approx(cl0 * q_area, rel=1e-3)
    assert metrics["fy_amplitude_n"] == pytest.approx(cl1 * q_area, rel=1e-3)
    for key, value in metrics.items():
        if key == "analysis_window_s":
            assert all(type(v) is float for v in value)
        elif key == "shedding_cycles":
            assert type(value) is int
        else:
            assert type(value) is float, key
    json.dumps(metrics)


def _alternating_periods(periods: list[float], samples_per_s: int = 2000):
    """A sine that crosses zero upwards at 0, p_1, p_1 + p_2, ...: its phase advances 2π per
    period. A quarter of a 1 s cycle before the first crossing and after the last keeps the
    mean at zero, so the mean crossings are the zero crossings."""
    edges = np.concatenate([[0.0], np.cumsum(periods)])
    t = np.linspace(-0.25, edges[-1] + 0.25, int((edges[-1] + 0.5) * samples_per_s) + 1)
    cycle = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(periods) - 1)
    phase = 2.0 * np.pi * (cycle + (t - edges[cycle]) / np.diff(edges)[cycle])
    phase[t < 0.0] = 2.0 * np.pi * t[t < 0.0]
    after = t > edges[-1]
    phase[after] = 2.0 * np.pi * (len(periods) + t[after] - edges[-1])
    return t, np.sin(phase)


def test_mean_crossing_periods_recover_the_cycles():
    """Upward mean crossings fall at the cycle starts, so the periods come back (to the
    linear interpolation between samples)."""
    periods = [0.9, 1.1] * 5
    t, x = _alternating_periods(periods)
    assert mean_crossing_periods(t, x, (t[0], t[-1])) == pytest.approx(periods, abs=1e-5)


def test_crossing_strouhal_standard_error_of_alternating_periods():
    """Periods alternating 0.9 and 1.1 s: p̄ = 1 s, s_p = 0.1·sqrt(n/(n−1)) for even n, so
    St = D/(U p̄) and its standard error St·s_p/(p̄ √n) = 0.1 St/sqrt(n − 1). U/D = 50 Hz
    puts the low-pass (St 1, i.e. 50 Hz) well above the signal, but the kinks where the
    period changes have harmonics beyond it, so the filtered crossings move by about 2e-4 of
    a period: St is checked to 1e-3 (its standard error here is 3 %), and the standard error,
    which the filter moves by 0.4 %, to 1 %."""
    D, U = 0.1, 5.0
    periods = [0.9, 1.1] * 6
    t, x = _alternating_periods(periods)
    result = crossing_strouhal(t, 0.3 * x, D, U, (t[0], t[-1]))
    n = result["shedding_cycles"]
    assert n == 12
    assert result["strouhal_zero_crossing"] == pytest.approx(D / U, rel=1e-3)
    assert result["strouhal_standard_error"] == pytest.approx(0.1 * (D / U) / math.sqrt(n - 1),
                                                              rel=1e-2)


def test_crossing_strouhal_without_cycles_is_nan():
    t = np.linspace(0.0, 1.0, 101)
    result = crossing_strouhal(t, np.zeros_like(t), 0.1, 1.0, None)
    assert result["shedding_cycles"] == 0 and math.isnan(result["strouhal_zero_crossing"])


def _ar1(rng: np.random.Generator, phi: float, n: int) -> np.ndarray:
    """An AR(1) series x_k = φ x_{k-1} + e_k (unit white noise e), started stationary."""
    from scipy.signal import lfilter

    x0 = rng.standard_normal() / math.sqrt(1.0 - phi**2)
    return lfilter([1.0], [1.0, -phi], rng.standard_normal(n), zi=[phi * x0])[0]


def test_window_mean_uncertainty_of_an_ar1_series_matches_its_exact_correlation_time():
    """AR(1) with φ = 0.9 at Δt = 1 s: ρ_k = φ^k, so τ_int = ½ + φ/(1 − φ) = 9.5 s and the
    mean's variance is 2 τ_int σ²/N with σ² = 1/(1 − φ²)."""
    phi, n = 0.9, 200_000
    x = _ar1(np.random.default_rng(1), phi, n)
    result = window_mean_uncertainty(np.arange(n, dtype=float), x, (0.0, float(n)))
    tau = 0.5 + phi / (1.0 - phi)
    assert result["correlation_time_s"] == pytest.approx(tau, rel=0.05)
    assert result["standard_error"] == pytest.approx(
        math.sqrt(2.0 * tau / (n * (1.0 - phi**2))), rel=0.05)
    assert result["independent_samples"] == pytest.approx(n / (2.0 * tau), rel=0.05)


def test_window_mean_uncertainty_is_calibrated_when_the_window_holds_many_correlation_times():
    """Over 400 AR(1) windows (φ = 0.8, N = 2000: about 220 independent samples) the window
    mean of a zero-mean series, divided by its standard error, has a spread of 1 (it would be
    √(2 τ_int) ≈ 3 with the naive s/√N)."""
    rng = np.random.default_rng(2)
    t = np.arange(2000, dtype=float)
    z = []
    for _ in range(400):
        r = window_mean_uncertainty(t, _ar1(rng, 0.8, t.size), (0.0, 2000.0))
        z.append(r["mean"] / r["standard_error"])
    assert np.std(z) == pytest.approx(1.0, abs=0.1)


def test_window_mean_uncertainty_of_white_noise_and_of_a_constant():
    n = 100_000
    t = np.linspace(0.0, 1.0, n)
    noise = np.random.default_rng(3).standard_normal(n)
    result = window_mean_uncertainty(t, noise, (0.0, 1.0))
    assert result["standard_error"] == pytest.approx(1.0 / math.sqrt(n), rel=0.03)
    assert result["correlation_time_s"] == pytest.approx(0.5 * (t[1] - t[0]), rel=0.03)
    flat = window_mean_uncertainty(t, np.full(n, 2.5), (0.0, 1.0))
    assert flat["mean"] == 2.5 and flat["standard_error"] == 0.0


def test_window_mean_uncertainty_sums_the_linear_autocorrelation_up_to_its_first_zero():
    """On 50 samples, against a direct sum: ρ_k = Σ_i d_i d_{i+k} / Σ_i d_i² (linear, not
    circular: no wrap-around), τ_int = Δt (½ + ρ_1 + ... + ρ_K), K the last lag before the
    first ρ_k ≤ 0."""
    rng = np.random.default_rng(4)
    x = _ar1(rng, 0.7, 50)
    dt = 0.02
    d = x - x.mean()
    rho = np.correlate(d, d, "full")[d.size - 1:] / np.dot(d, d)
    k = 1
    while rho[k] > 0.0:
        k += 1
    assert 2 <= k - 1 <= 10  # a cut that a wrong index or a circular correlation would move
    tau = dt * (0.5 + rho[1:k].sum())
    result = window_mean_uncertainty(dt * np.arange(50), x, (0.0, 1.0))
    assert result["correlation_time_s"] == pytest.approx(tau, rel=1e-12)
    assert result["standard_error"] == pytest.approx(
        x.std(ddof=1) * math.sqrt(2.0 * tau / (50 * dt)), rel=1e-12)
    circular = np.array([np.dot(d, np.roll(d, -j)) for j in range(d.size)]) / np.dot(d, d)
    assert not np.allclose(circular[1:k], rho[1:k], rtol=1e-3)


def test_window_mean_uncertainty_of_a_constant_with_round_off():
    flat = window_mean_uncertainty(np.linspace(0.0, 1.0, 20), [0.1] * 20, (0.0, 1.0))
    assert flat["standard_error"] == 0.0 and flat["independent_samples"] == 20.0


def test_window_mean_uncertainty_refuses_uneven_sampling():
    t = np.concatenate([np.linspace(0.0, 1.0, 50), np.linspace(1.1, 3.0, 20)])
    with pytest.raises(ValueError, match="evenly sampled"):
        window_mean_uncertainty(t, np.sin(t), (0.0, 3.0))


def test_body_metrics_of_constant_lift_gives_nan_frequency():
    t = np.linspace(0.0, 10.0, 1001)
    metrics = body_metrics(t, np.full_like(t, 2.0), np.zeros_like(t), 1.0, 1.0, 1.0, 1.0, None)
    assert math.isnan(metrics["shedding_frequency_hz"]) and math.isnan(metrics["strouhal"])
    assert metrics["cd_mean"] == pytest.approx(4.0)
    json.dumps(metrics)  # nan is allowed


# Start-up Poiseuille flow (Morris, Fox & Zhu 1997), in deliberately non-unit units.
L, NU, F = 0.5, 1e-2, 2e-3
V_MAX = F * L**2 / (8.0 * NU)


def test_poiseuille_steady_limit_is_parabola():
    y = np.linspace(0.0, L, 101)
    v = poiseuille_startup_velocity(y, 100.0 * L**2 / NU, F, NU, L)
    np.testing.assert_allclose(v, F / (2.0 * NU) * y * (L - y), rtol=0, atol=1e-12 * V_MAX)
    assert v[50] == pytest.approx(V_MAX, rel=1e-12)


def test_poiseuille_starts_at_rest():
    y = np.linspace(0.0, L, 101)
    v = poiseuille_startup_velocity(y, 0.0, F, NU, L)
    assert np.max(np.abs(v)) < 1e-3 * V_MAX


@pytest.mark.parametrize("t", [0.0, 0.01, 0.1, 1.0])
def test_poiseuille_no_slip_walls(t):
    v = poiseuille_startup_velocity(np.array([0.0, L]), t * L**2 / NU, F, NU, L)
    np.testing.assert_allclose(v, 0.0, atol=1e-12 * V_MAX)


def test_poiseuille_satisfies_forced_heat_equation():
    t = 0.1 * L**2 / NU
    y = np.linspace(0.1 * L, 0.9 * L, 9)
    dy, dt = 1e-3 * L, 1e-4 * t
    dv_dt = (poiseuille_startup_velocity(y, t + dt, F, NU, L)
             - poiseuille_startup_velocity(y, t - dt, F, NU, L)) / (2.0 * dt)
    d2v_dy2 = (poiseuille_startup_velocity(y + dy, t, F, NU, L)
               - 2.0 * poiseuille_startup_velocity(y, t, F, NU, L)
               + poiseuille_startup_velocity(y - dy, t, F, NU, L)) / dy**2
    rhs = NU * d2v_dy2 + F
    # The flow is still accelerating at this time, so the check is not trivially 0 = 0.
    assert np.min(dv_dt) > 0.1 * F
    np.testing.assert_allclose(dv_dt, rhs, rtol=1e-3, atol=1e-3 * F)


def test_relative_l2_error():
    exact = np.array([3.0, 4.0])  # norm 5
    assert relative_l2_error(exact, exact) == 0.0
    assert relative_l2_error(exact + np.array([0.0, 0.5]), exact) == pytest.approx(0.1)
    assert relative_l2_error(np.zeros(2), exact) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        relative_l2_error(np.ones(2), np.zeros(2))
    with pytest.raises(ValueError):
        relative_l2_error(np.ones(3), exact)


def test_body_metrics_filter_out_acoustic_noise():
    """Shedding at St 0.2 under acoustic noise at St 4 (of the size a weakly compressible run
    shows): the filtered amplitude and spectrum recover the shedding, the raw values keep the
    noise."""
    rho, U, D = 1000.0, 1.0, 0.1
    q_area = 0.5 * rho * U**2 * D
    f = 0.2 * U / D
    t = np.linspace(0.0, 20.0, 8001)
    fy = q_area * (0.3 * np.sin(2 * np.pi * f * t) + 0.5 * np.sin(2 * np.pi * 20 * f * t))
    metrics = body_metrics(t, np.full_like(t, q_area), fy, rho, U, D, D, None)
    assert metrics["cl_amplitude"] == pytest.approx(0.3, rel=0.01)
    assert metrics["cl_amplitude_raw"] > 0.7
    assert metrics["strouhal"] == pytest.approx(0.2, rel=1e-3)
    assert metrics["fy_amplitude_n"] == pytest.approx(0.3 * q_area, rel=0.01)


def test_band_mark_shows_a_near_miss_with_the_digit_that_misses():
    """The report's band marks: a value that three decimals would round into its band is
    printed with four, so that "MISSED" never stands next to a number inside the band."""
    from coupling.flow_report import _band_mark

    assert _band_mark(0.20046, (0.19, 0.20)) == "0.2005 (MISSED)"
    assert _band_mark(0.1953, (0.19, 0.20)) == "0.195 (in band)"
    assert _band_mark(0.208, (0.19, 0.20)) == "0.208 (MISSED)"


def test_crossing_cell_recomputes_from_the_forces_csv_of_an_older_run(tmp_path):
    """A summary recorded before the crossing keys existed: the report cell comes from the
    run's forces CSV through the same crossing_strouhal, so both paths give one number."""
    from coupling.flow_report import crossing_cell

    D, U = 0.1, 1.0
    t = np.linspace(0.0, 6.0, 1201)
    cl = 0.6 * np.sin(2.0 * np.pi * 2.0 * t)  # St = 2 Hz · 0.1 m / 1 m/s = 0.2
    np.savetxt(tmp_path / "forces_cylinder.csv", np.column_stack([t, cl]), delimiter=",",
               header="t,Cl", comments="")
    summary = {"config": {"bodies": {"cylinder": {"diameter": D}}},
               "metrics": {"inflow_speed_m_s": U,
                           "bodies": {"cylinder": {"analysis_window_s": [3.4, 5.9]}}}}
    expected = crossing_strouhal(t, cl, D, U, (3.4, 5.9))
    assert expected["shedding_cycles"] == 4  # upward crossings at 3.5, 4.0, ..., 5.5 s
    # 100 samples a cycle, and the low-pass of a series whose ends do not join
    assert expected["strouhal_zero_crossing"] == pytest.approx(0.2, rel=1e-4)
    assert crossing_cell(summary, tmp_path) == "0.2000 ± 0.0000 (4)"
    summary["metrics"]["bodies"]["cylinder"].update(expected)
    assert crossing_cell(summary, tmp_path / "absent") == "0.2000 ± 0.0000 (4)"


def test_currents_table_lists_a_failed_run_and_marks_a_lid(tmp_path):
    from coupling.flow_report import currents_section

    failed = {"status": "failed", "wall_time_s": 4010.0,
              "config": {"boundaries": {"lid": False}, "time": {"end": 4.0}},
              "diagnostic": {"step": 17379, "time_s": 3.2598, "likely_cause": "a | b"}}
    lid = {"status": "completed", "wall_time_s": 2266.0,
           "config": {"boundaries": {"lid": True}, "fluid": {"dp": 0.1 / 6},
                      "bodies": {"pier": {"diameter": 0.1}}},
           "metrics": {"reynolds": 1e4, "inflow_speed_m_s": 0.1,
                       "bodies": {"pier": {"cd_mean": 0.83, "cl_amplitude": 0.257,
                                           "fy_amplitude_n": 0.0385, "strouhal": 0.078}}}}
    runs = {"current-re5e4-3d": failed, "current-re1e4-3d": lid}
    lines: list[str] = []
    currents_section(lines, runs.get, lambda run: f"| {run} | missing |", lambda s: "rev",
                     str, tmp_path, tmp_path / "img")
    assert ("| current-re5e4-3d | failed at step 17379, t = 3.26 s of 4 s: a / b | | | | | | | "
            "4010 s | rev |") in lines
    row = next(line for line in lines if line.startswith("| current-re1e4-3d"))
    assert row.startswith("| current-re1e4-3d (rigid lid) | 1e+04 | 0.1 | 6 | 0.830")
    assert "| current-re214 | missing |" in lines


def test_corrected_coefficients_of_a_run_and_the_runs_it_refuses():
    """The report's correction reads β = D/H from the run's config: the period across a 2D
    periodic domain. A walled channel (DFG 2D-1), a 3D pier or a flag is refused, naming
    why; a steady wake's St, stored as null, stays nan."""
    from coupling.config import load_case
    from coupling.flow_report import corrected_coefficients

    from .conftest import CASES

    b = {"cd_mean": 1.3, "cl_amplitude": 0.57, "strouhal": 0.2}

    def summary(case: str, *sets: str) -> dict:
        return {"case": case, "config": load_case(CASES / case, list(sets)).to_dict(),
                "metrics": {"bodies": {"cylinder": dict(b)}}}

    assert corrected_coefficients(summary("cylinder-re200")) == blockage_corrected(
        1.3, 0.57, 0.2, 0.05)
    narrow = summary("cylinder-re200", "geometry.tank_size=[2.4,1.0]",
                     "geometry.water_size=[2.4,1.0]", "bodies.cylinder.center=[0.8,0.5]")
    assert corrected_coefficients(narrow)["blockage"] == pytest.approx(0.1)
    steady = summary("cylinder-re200")
    steady["metrics"]["bodies"]["cylinder"]["strouhal"] = None  # nan, as JSON stores it
    assert math.isnan(corrected_coefficients(steady)["strouhal"])
    with pytest.raises(ValueError, match=r"dfg-2d-1: .*boundaries.y = 'walls'"):
        corrected_coefficients(summary("dfg-2d-1"))
    with pytest.raises(ValueError, match="3D, with 1 body or bodies"):
        corrected_coefficients(summary("current-re214-3d"))
    with pytest.raises(ValueError, match="body 'cylinder' is a 'cylinder-bar'"):
        corrected_coefficients(summary("cylinder-re200", "bodies.cylinder.shape=cylinder-bar",
                                       "bodies.cylinder.bar_length=0.3",
                                       "bodies.cylinder.bar_thickness=0.02"))


def test_convergence_table_gives_each_refinement_step_and_skips_unfinished_runs(tmp_path):
    """The report's convergence rows: the change from the coarser row in brackets, a run that
    did not complete left out, and no table at all below two completed runs."""
    from coupling.config import load_case
    from coupling.flow_report import convergence_table

    from .conftest import CASES

    def run(dp: float, cd: float, status: str = "completed") -> dict:
        return {"status": status, "wall_time_s": 100.0, "particles": {"total": 1000},
                "config": load_case(CASES / "cylinder-re100", [f"fluid.dp={dp}"]).to_dict(),
                "metrics": {"inflow_speed_m_s": 1.0, "bodies": {"cylinder": {
                    "cd_mean": cd, "cl_amplitude": 0.25, "strouhal": 0.17,
                    "analysis_window_s": [3.5, 6.0], "strouhal_zero_crossing": 0.17,
                    "strouhal_standard_error": 0.001, "shedding_cycles": 4}}}}

    runs = {"a": run(0.01, 1.0), "b": run(0.1 / 15, 1.25), "c": run(0.005, 9.0, "failed")}
    lines: list[str] = []
    values = convergence_table(lines, runs.get, lambda s: "rev", tmp_path,
                               {10: "a", 15: "b", 20: "c"})
    assert sorted(values) == [10, 15]
    assert values[15]["cd_mean"] == 1.25
    rows = [line for line in lines if line.startswith("| 1")]
    assert [row.split(" | ")[2] for row in rows] == ["1.0000", "1.2500 (+0.2500)"]
    empty: list[str] = []
    assert convergence_table(empty, runs.get, str, tmp_path, {15: "b", 20: "c"}) == {}
    assert empty == []
    steady: list[str] = []
    values = convergence_table(steady, runs.get, lambda s: "rev", tmp_path, {10: "a", 15: "b"},
                               steady=True)
    assert values == {10: {"cd_mean": 1.0}, 15: {"cd_mean": 1.25}}
    assert steady[0] == "| D/dp | particles | mean Cd | wall time | commit |"
    assert [row.split(" | ")[2] for row in steady[2:]] == ["1.0000", "1.2500 (+0.2500)"]
    assert all(row.count("|") == 6 for row in steady[1:])


@pytest.mark.parametrize("order", [1.0, 2.0, 1.37])
def test_richardson_extrapolation_recovers_an_exact_power_law(order):
    """f(h) = 5.58 - 3 h^p at h = 0.1, 0.05, 0.025: the order p and the limit 5.58 exactly."""
    coarse, medium, fine = (5.58 - 3.0 * h**order for h in (0.1, 0.05, 0.025))
    got = richardson_extrapolation(coarse, medium, fine)
    assert got["order"] == pytest.approx(order, rel=1e-12)
    assert got["limit"] == pytest.approx(5.58, rel=1e-12)
    assert got["step_ratio"] == pytest.approx(2.0**-order, rel=1e-12)


def test_richardson_extrapolation_with_refinement_3():
    coarse, medium, fine = (1.0 + 0.5 * h for h in (0.09, 0.03, 0.01))
    got = richardson_extrapolation(coarse, medium, fine, refinement=3.0)
    assert got["order"] == pytest.approx(1.0, rel=1e-12)
    assert got["limit"] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("values", [(1.0, 2.0, 1.5), (1.0, 2.0, 3.5), (1.0, 1.0, 1.2)])
def test_richardson_extrapolation_refuses_steps_that_do_not_shrink_monotonically(values):
    """A sign change, a growing step or a zero first step: no order, no limit."""
    got = richardson_extrapolation(*values)
    assert math.isnan(got["order"]) and math.isnan(got["limit"])


def test_dfg_convergence_line_gives_the_steps_and_the_limit():
    """The report's DFG convergence line: the steps and their ratio, the Richardson limit
    where they shrink, none where they do not, and no line until all three runs completed."""
    from coupling.flow_report import DFG_RESOLUTION, dfg_convergence

    def runs(*cds: float, status: str = "completed") -> dict:
        return {name: {"status": status, "metrics": {"bodies": {"cylinder": {"cd_mean": cd}}}}
                for name, cd in zip(DFG_RESOLUTION.values(), cds, strict=True)}

    def pct(x: float) -> str:
        return f"{100 * x:+.1f} %"

    lines: list[str] = []
    dfg_convergence(lines, runs(5.38, 5.46, 5.50).get, pct)
    assert "steps +0.0800 and +0.0400, their ratio 0.50" in lines[0]
    assert "Observed order 1.00; the Richardson limit is 5.540, -0.7 % from 5.58" in lines[0]
    lines = []
    dfg_convergence(lines, runs(5.38, 5.46, 5.40).get, pct)
    assert "no extrapolated limit" in lines[0]
    lines = []
    dfg_convergence(lines, runs(5.38, 5.46, 5.50, status="failed").get, pct)
    assert lines == []


def test_first_order_limit_recovers_a_first_order_error():
    """f(D/dp) = 2.33 - 2.8/(D/dp) at D/15 and D/20: the limit 2.33 exactly."""
    coarse, fine = (2.33 - 2.8 / n for n in (15, 20))
    assert first_order_limit(coarse, fine, 15, 20) == pytest.approx(2.33, rel=1e-12)
    assert first_order_limit(2.0, 2.0, 15, 20) == 2.0


def test_re200_resolution_section_takes_a_fourth_run():
    """The report's Re 200 convergence block at 10 D with the three recorded runs, and with a
    fourth (a D/30 summary made from the D/25 one, Cd raised by 0.05): the count of D/dp in
    words, the D/25-D/30 test named only when that run exists, its row with its step, the
    scaled-case line taken from the finest run over D/20, and the D/20 repeat's line only
    once the repeat has completed and D/30 exists."""
    import copy
    from pathlib import Path

    from coupling.flow_report import (
        RE200_D20_10D_REPEAT,
        RE200_RESOLUTION_10D,
        resolution_section,
    )

    runs_dir = Path(__file__).resolve().parents[1] / "docs" / "runs"
    recorded = {name: json.loads((runs_dir / name / "summary.json").read_text())
                for name in (*list(RE200_RESOLUTION_10D.values())[:3], "cylinder-re200",
                             "cylinder-re200-d-over-dp-15")}

    def section(runs: dict) -> str:
        lines: list[str] = []
        resolution_section(lines, runs.get, lambda s: "rev", runs_dir)
        start = next(i for i, line in enumerate(lines) if line.startswith("### Re 200"))
        return "\n".join(lines[start:])

    three = section({**recorded, RE200_RESOLUTION_10D[30]: None})
    assert "at three D/dp" in three and "D/25–D/30" not in three
    assert "D/25 over D/20 ratios" in three
    fourth = copy.deepcopy(recorded[RE200_RESOLUTION_10D[25]])
    fourth["config"]["fluid"]["dp"] = 0.1 / 30
    fourth["metrics"]["bodies"]["cylinder"]["cd_mean"] += 0.05
    four = section({**recorded, RE200_RESOLUTION_10D[30]: fourth})
    assert "at four D/dp" in four and "the D/25–D/30 change at most 2/3" in four
    assert "| 30 | " in four and "(+0.0500)" in four
    assert "D/30 over D/20 ratios" in four
    assert "D/20 run repeated" not in four
    repeat = copy.deepcopy(recorded[RE200_RESOLUTION_10D[20]])
    repeat["metrics"]["bodies"]["cylinder"]["cl_amplitude"] += 0.02
    repeat["metrics"]["bodies"]["cylinder"]["strouhal"] -= 0.003
    repeat["provenance"]["git_revision"] = "0" * 40
    assert "D/20 run repeated" not in section({**recorded, RE200_D20_10D_REPEAT: repeat,
                                                RE200_RESOLUTION_10D[30]: None})
    failed = {**repeat, "status": "failed"}
    assert "D/20 run repeated" not in section({**recorded, RE200_RESOLUTION_10D[30]: fourth,
                                                RE200_D20_10D_REPEAT: failed})
    with_repeat = section({**recorded, RE200_RESOLUTION_10D[30]: fourth,
                           RE200_D20_10D_REPEAT: repeat})
    assert "the D/20 row's at rev" in with_repeat
    # D/30 here is the D/25 run with Cd + 0.05, so the Cl tolerance is a quarter of D/25's step
    cl_tolerance = abs(recorded[RE200_RESOLUTION_10D[25]]["metrics"]["bodies"]["cylinder"]
                       ["cl_amplitude"] - recorded[RE200_RESOLUTION_10D[20]]["metrics"]
                       ["bodies"]["cylinder"]["cl_amplitude"]) / 4
    assert f"(+0.0200, within {cl_tolerance:.4f})" in with_repeat
    assert "(-0.0030, beyond 0.0025)" in with_repeat
    assert "mean Cd 1.3364 (+0.0000, within" in with_repeat


def test_re100_background_section_sums_the_gauge_and_background_parts():
    """The report's Re 100 background-pressure block: nothing until a repeat exists; then the
    recorded run's row without a background part, and each repeat's P_b, cd_background with
    its source and the sum cd_mean + cd_background."""
    import copy
    from pathlib import Path

    from coupling.flow_report import re100_background_section

    runs_dir = Path(__file__).resolve().parents[1] / "docs" / "runs"
    record = json.loads((runs_dir / "cylinder-re100" / "summary.json").read_text())
    half = copy.deepcopy(record)
    half["config"]["fluid"]["background_pressure"] = 750.0
    half["metrics"]["bodies"]["cylinder"].update(cd_mean=1.25, cd_background=0.0125,
                                                 cd_background_from="forces")

    def section(runs: dict) -> list[str]:
        lines: list[str] = []
        re100_background_section(lines, runs.get, lambda s: "rev", lambda x: "pct")
        return lines

    assert section({"cylinder-re100": record}) == []
    lines = section({"cylinder-re100": record, "cylinder-re100-pb-750": half})
    rows = [line for line in lines if line.startswith("| cylinder-re100")]
    assert len(rows) == 2 and "| 1500 | " in rows[0] and "| – | – | – |" in rows[0]
    assert "| 750 | 1.250 (MISSED) | +0.0125 | forces | 1.2625 |" in rows[1]


def test_drag_parts_split_the_mean_cd_over_the_window(tmp_path):
    """A forces CSV whose pressure force is 0.6 of Fx inside the analysis window and 0.2
    outside it: the pressure part is 0.6 of the summary's mean Cd, the viscous part the rest,
    and a run without the CSV gives NaN."""
    from coupling.flow_report import drag_parts

    t = np.linspace(0.0, 8.0, 401)
    fx = 10.0 + 0.1 * np.sin(t)
    share = np.where(t >= 6.0, 0.6, 0.2)
    rows = np.column_stack([t, fx, share * fx])
    np.savetxt(tmp_path / "forces_cylinder.csv", rows, delimiter=",",
               header="t,Fx,Fx_pressure", comments="")
    summary = {"metrics": {"bodies": {"cylinder": {"cd_mean": 5.0,
                                                   "analysis_window_s": [6.0, 8.0]}}}}
    pressure, viscous = drag_parts(summary, tmp_path)
    assert pressure == pytest.approx(3.0, rel=1e-12)
    assert viscous == pytest.approx(2.0, rel=1e-12)
    assert all(math.isnan(x) for x in drag_parts(summary, tmp_path / "absent"))


def test_wall_time_of_a_resumed_run_gives_every_legs_loop_time():
    """A resumed run's table cell: its last leg's wall time, the steps it covers, and the loop
    time of all its legs where the summary has it; a run in one leg shows its wall time only."""
    from coupling.flow_report import wall_time

    resumed = {"wall_time_s": 1859.4, "steps": 25104, "steps_this_run": 6813,
               "loop_time_s": 1850.0, "loop_time_total_s": 6583.7}
    assert wall_time(resumed) == ("1859 s (resumed: the last 6813 of 25104 steps; 6584 s of "
                                  "loop time in all)")
    assert wall_time({**resumed, "loop_time_total_s": 1850.0}) == (
        "1859 s (resumed: the last 6813 of 25104 steps)")
    assert wall_time({"wall_time_s": 746.2, "steps": 16380}) == "746 s"


def test_scheme_label_names_what_differs_from_the_default_walls_and_body():
    """The report's scheme cell: kernel, h/dp and shifting, plus a two-sided body, a wall
    type other than Adami's and a no-slip velocity other than Adami's when a run has them."""
    from coupling.flow_report import scheme_label

    fluid = {"kernel": "wendland_c2", "h_factor": 2.0, "shifting": "lind"}
    plain = {"config": {"fluid": fluid, "walls": {"type": "adami"}, "bodies": {"c": {}}}}
    assert scheme_label(plain) == "Wendland C2, h = 2 dp, shifting lind"
    dbc = {"config": {"fluid": fluid, "walls": {"type": "dbc"},
                      "bodies": {"c": {"two_sided": True}}}}
    assert scheme_label(dbc) == "Wendland C2, h = 2 dp, shifting lind, two-sided body, DBC walls"
    linear = {"config": {"fluid": fluid, "walls": {"type": "adami", "no_slip_velocity": "linear"},
                         "bodies": {"c": {}}}}
    assert scheme_label(linear) == "Wendland C2, h = 2 dp, shifting lind, linear no-slip velocity"


def test_shifting_line_gives_each_change_as_a_share_of_the_refinement_step():
    """The report's A = 4 line: a Cl amplitude 0.25 above D/20's, whose D/30 is 1.0 above,
    is a quarter of the step; nothing is written before the run completes."""
    from coupling.flow_report import RE200_D20_10D_SHIFTING_4, shifting_line

    by_per_d = {20: {"cd_mean": 1.3, "cl_amplitude": 0.5, "strouhal": 0.2},
                30: {"cd_mean": 1.4, "cl_amplitude": 1.5, "strouhal": 0.19}}
    run = {"status": "completed", "wall_time_s": 10.0,
           "metrics": {"bodies": {"cylinder": {"cd_mean": 1.35, "cl_amplitude": 0.75,
                                               "strouhal": 0.2}}}}
    lines = []
    shifting_line(lines, lambda name: run if name == RE200_D20_10D_SHIFTING_4 else None,
                  lambda s: "abc1234", by_per_d)
    assert "Cl amplitude 0.7500 (+0.2500, 25 % of the D/20–D/30 step +1.0000)" in lines[-1]
    assert "mean Cd 1.3500 (+0.0500, 50 % of the D/20–D/30 step +0.1000)" in lines[-1]
    lines = []
    shifting_line(lines, lambda name: {**run, "status": "stopped"}, lambda s: "", by_per_d)
    assert lines == []
