"""Post-processing of body force time series: coefficients, lift statistics, shedding frequency.

Pure numpy, no solver state: every function takes plain arrays (time in s, forces in N, or N/m
per unit span in 2D) and returns floats or arrays, so the same code serves the 2D cylinder
benchmarks, the 3D vertical cylinder and the tests.

Conventions
-----------
* The dynamic pressure is q = ½ ρ U², with U the reference (free-stream or mean inflow) speed.
* In 2D the forces are per unit span, so the reference "area" is the diameter D (m²/m).
* Statistics are taken over an analysis window [t0, t1]; by default the last half of the series,
  so that the start-up transient is left out (see :func:`analysis_window`).

The blockage correction (:func:`blockage_corrected`) is derived here from potential-flow images
(see :func:`solid_blockage`, :func:`wake_blockage` and :func:`wake_buoyancy_drag`); the unit
tests check the image sums numerically, and docs/validation.md tests the whole correction on
one case at three widths. It is reported beside the measured coefficients, never in their place.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

# Fewer samples than this cannot give a meaningful mean, spread or spectrum.
MIN_WINDOW_SAMPLES = 8
# Below this many estimated independent samples, window_mean_uncertainty's standard error
# runs low by over 10 % (its docstring's AR(1) measurements): read it as a lower bound.
FEW_INDEPENDENT_SAMPLES = 30
# Zero-padding factor of the FFT: the bin spacing is 1/(8 T), so the parabolic refinement
# works on a well-resolved main lobe.
ZERO_PAD_FACTOR = 8


def force_coefficient(force: ArrayLike, rho: float, speed: float,
                      area: float) -> np.ndarray | float:
    """Force coefficient C = F / (½ ρ U² A).

    The standard non-dimensional force (e.g. Anderson, *Fundamentals of Aerodynamics*, §1.5):
    drag coefficient for the in-line force, lift coefficient for the transverse one. In 2D,
    ``force`` is per unit span and ``area`` is the diameter D.

    Works element-wise on arrays; a scalar force gives a float.
    """
    q_area = 0.5 * float(rho) * float(speed) ** 2 * float(area)
    if not np.isfinite(q_area) or q_area <= 0.0:
        raise ValueError(f"½ ρ U² A must be positive and finite, got rho={rho}, speed={speed}, "
                         f"area={area}")
    coefficient = np.asarray(force, dtype=float) / q_area
    return float(coefficient) if coefficient.ndim == 0 else coefficient


def analysis_window(t: ArrayLike, window: Sequence[float] | None = None) -> tuple[float, float]:
    """The time window [t0, t1] over which statistics are taken.

    * ``window=None``: the last half of the series, t0 = t_first + ½ (t_last − t_first),
      t1 = t_last. Half the run is the usual compromise between discarding the start-up
      transient and keeping enough shedding cycles.
    * ``window=(t0, t1)`` with t1 > t0: that window, clipped to [t_first, t_last].

    Raises ValueError when ``window`` is not such a pair, or when fewer than
    ``MIN_WINDOW_SAMPLES`` (8) samples fall inside the (clipped) window.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError("t must be a non-empty 1D array of times")
    first, last = float(np.min(t)), float(np.max(t))
    if window is None:
        t0, t1 = first + 0.5 * (last - first), last
    else:
        try:
            lo, hi = (float(w) for w in window)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"window must be None or a pair (t0, t1), got {window!r}") from exc
        if not hi > lo:
            raise ValueError(f"window must have t1 > t0, got ({lo}, {hi})")
        t0, t1 = max(lo, first), min(hi, last)
    inside = int(np.count_nonzero((t >= t0) & (t <= t1)))
    if inside < MIN_WINDOW_SAMPLES:
        raise ValueError(f"only {inside} samples fall inside the analysis window [{t0}, {t1}] s "
                         f"(series spans [{first}, {last}] s); at least {MIN_WINDOW_SAMPLES} "
                         "are needed")
    return t0, t1


def _windowed(t: ArrayLike, signal: ArrayLike,
              window: Sequence[float] | None) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Time-sorted samples of ``signal`` inside the analysis window, and the window itself."""
    t = np.asarray(t, dtype=float)
    signal = np.asarray(signal, dtype=float)
    if signal.shape != t.shape:
        raise ValueError(f"t and signal must have the same shape, got {t.shape} and "
                         f"{signal.shape}")
    t0, t1 = analysis_window(t, window)
    mask = (t >= t0) & (t <= t1)
    order = np.argsort(t[mask], kind="stable")
    return t[mask][order], signal[mask][order], t0, t1


def lift_statistics(t: ArrayLike, cl: ArrayLike,
                    window: Sequence[float] | None = None) -> dict[str, float]:
    """Mean, rms and amplitude of a lift coefficient over the analysis window.

    * ``cl_mean`` = mean(C_L)
    * ``cl_rms`` = sqrt(mean((C_L − mean C_L)²)), the rms of the fluctuation (population std);
      for C_L = A sin(2πft) + c over whole periods this is A/√2.
    * ``cl_amplitude`` = (max C_L − min C_L)/2, half the peak-to-peak; A for the sine above.

    Sample means, so a non-uniform time step weights dense stretches more; outputs are
    usually uniform enough for this not to matter.
    """
    _, values, _, _ = _windowed(t, cl, window)
    return {
        "cl_mean": float(np.mean(values)),
        "cl_rms": float(np.std(values)),
        "cl_amplitude": float(0.5 * (np.max(values) - np.min(values))),
    }


def dominant_frequency(t: ArrayLike, signal: ArrayLike,
                       window: Sequence[float] | None = None,
                       max_frequency: float = math.inf) -> tuple[float, float]:
    """Frequency of the highest spectral peak of ``signal`` and a peak-quality ratio.

    Steps, inside the analysis window (see :func:`analysis_window`):

    1. resample on a uniform grid of as many points as there are samples (linear
       interpolation), because the solver's output times need not be uniform;
    2. remove the mean, so the zero bin does not leak into the lowest bins;
    3. apply a Hann window w_j = ½ (1 − cos(2πj/(n−1))) (Harris 1978, Proc. IEEE 66, 51–83),
       whose low side lobes keep noise and leakage away from the peak;
    4. zero-pad to at least 8 n points (next power of two) and take the real FFT;
    5. take the bin k of largest power, excluding the zero bin, and refine it by fitting a
       parabola through the log magnitudes a, b, c at bins k−1, k, k+1:
       δ = ½ (a − c)/(a − 2b + c), f = (k + δ) Δf  (quadratic interpolation of log-magnitude
       peaks, J. O. Smith, *Spectral Audio Signal Processing*, "Quadratic Interpolation of
       Spectral Peaks"; exact for a Gaussian lobe, and the Hann lobe is close to one).

    ``quality`` = peak power / median power over the non-zero bins. A clean shedding signal
    gives a ratio of many orders of magnitude; white noise gives a ratio of order ten, so
    callers can tell shedding from noise.

    The frequency is returned even when the window holds fewer than about two periods of it,
    but then the peak is barely resolved (the Hann main lobe is 4/T wide) and the value is
    only indicative; check ``f_peak·(t1 − t0) ≥ 2`` before trusting it.

    Returns (nan, nan) for a constant signal, which has no peak. With ``max_frequency`` the
    peak and the median are taken over the bins up to that frequency only (for a signal
    already low-passed there).
    """
    times, values, _, _ = _windowed(t, signal, window)
    n = times.size
    scale = float(np.max(np.abs(values)))
    if times[-1] <= times[0] or np.ptp(values) <= 1e-12 * max(scale, np.finfo(float).tiny):
        return float("nan"), float("nan")
    uniform = np.linspace(times[0], times[-1], n)
    dt = (times[-1] - times[0]) / (n - 1)
    resampled = np.interp(uniform, times, values)
    resampled -= np.mean(resampled)
    tapered = resampled * np.hanning(n)
    n_fft = 1 << int(np.ceil(np.log2(ZERO_PAD_FACTOR * n)))
    magnitude = np.abs(np.fft.rfft(tapered, n_fft))
    bins = np.arange(magnitude.size) / (n_fft * dt)
    magnitude = magnitude[bins <= max_frequency]
    power = magnitude**2
    if power.size < 3 or not np.any(power[1:] > 0.0):
        return float("nan"), float("nan")
    k = int(np.argmax(power[1:])) + 1
    offset = 0.0
    if k + 1 < magnitude.size:
        # A floor keeps log finite where a neighbour bin is exactly zero.
        floor = np.finfo(float).tiny
        a, b, c = np.log(np.maximum(magnitude[k - 1:k + 2], floor))
        curvature = a - 2.0 * b + c
        if curvature < 0.0:
            offset = float(np.clip(0.5 * (a - c) / curvature, -0.5, 0.5))
    frequency = (k + offset) / (n_fft * dt)
    median = float(np.median(power[1:]))
    quality = float(power[k] / median) if median > 0.0 else float("inf")
    return float(frequency), quality


def strouhal_number(frequency: float, diameter: float, speed: float) -> float:
    """Strouhal number St = f D / U (shedding frequency f, diameter D, reference speed U)."""
    if speed == 0.0:
        raise ValueError("speed must be non-zero")
    return float(frequency) * float(diameter) / float(speed)


def lowpass(t: ArrayLike, signal: ArrayLike, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """(uniform times, signal) with every Fourier component above ``cutoff`` (Hz) removed.

    The series is resampled onto a uniform grid of its own mean spacing and filtered by
    zeroing the FFT bins above the cutoff (zero phase, so peaks stay where they are).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(signal, dtype=float)
    grid = np.linspace(t[0], t[-1], t.size)
    values = np.interp(grid, t, x)
    if cutoff <= 0.0 or grid.size < 4:
        return grid, values
    spectrum = np.fft.rfft(values)
    freq = np.fft.rfftfreq(grid.size, grid[1] - grid[0])
    spectrum[freq > cutoff] = 0.0
    return grid, np.fft.irfft(spectrum, n=grid.size)


#: the lift statistics ignore content above this Strouhal number (see :func:`body_metrics`)
STROUHAL_CUTOFF = 1.0


def mean_crossing_periods(t: ArrayLike, signal: ArrayLike,
                          window: Sequence[float] | None = None) -> np.ndarray:
    """Periods between successive upward crossings of the signal's mean inside the window.

    A crossing lies between samples j and j+1 where x_j < x̄ ≤ x_{j+1} (x̄ the window mean);
    its time is the linear interpolation t_c = t_j + (x̄ − x_j)(t_{j+1} − t_j)/(x_{j+1} − x_j).
    The periods are p_i = t_{c,i+1} − t_{c,i}: n + 1 crossings give n periods, i.e. n whole
    cycles. Pass a low-passed signal, since noise near the mean adds false crossings.
    """
    times, values, _, _ = _windowed(t, signal, window)
    x = values - np.mean(values)
    up = np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))
    crossings = times[up] - x[up] * (times[up + 1] - times[up]) / (x[up + 1] - x[up])
    return np.diff(crossings)


def crossing_strouhal(t: ArrayLike, cl: ArrayLike, diameter: float, speed: float,
                      window: Sequence[float] | None = None) -> dict[str, float | int]:
    """The Strouhal number from the lift's mean crossings, with its standard error.

    A check on the spectral St that also says how well the window pins it down. With the
    periods p_1..p_n of :func:`mean_crossing_periods` (after the low-pass at St =
    :data:`STROUHAL_CUTOFF` that :func:`body_metrics` uses):

    * ``strouhal_zero_crossing`` = D / (U p̄), p̄ the mean period (n p̄ is the time spanned by
      the n whole cycles, so this is the cycles' own average frequency);
    * ``strouhal_standard_error`` = St · s_p / (p̄ √n), s_p the sample standard deviation of
      the periods (ddof 1): the first-order error of 1/p̄ for independent periods (nan when
      n < 2). Successive shedding periods are correlated, so read it as an order of
      magnitude, not a confidence interval;
    * ``shedding_cycles`` = n.
    """
    t = np.asarray(t, dtype=float)
    cl = np.asarray(cl, dtype=float)
    order = np.argsort(t, kind="stable")
    t_f, cl_f = lowpass(t[order], cl[order], STROUHAL_CUTOFF * speed / diameter)
    return _filtered_crossing_strouhal(t_f, cl_f, diameter, speed, analysis_window(t, window))


def _filtered_crossing_strouhal(t_f: np.ndarray, cl_f: np.ndarray, diameter: float, speed: float,
                                span: tuple[float, float]) -> dict[str, float | int]:
    """:func:`crossing_strouhal` of a lift already low-passed, over the window ``span``."""
    periods = mean_crossing_periods(t_f, cl_f, span)
    n = int(periods.size)
    if n == 0:
        return {"strouhal_zero_crossing": float("nan"), "strouhal_standard_error": float("nan"),
                "shedding_cycles": 0}
    mean = float(np.mean(periods))
    st = strouhal_number(1.0 / mean, diameter, speed)
    error = st * float(np.std(periods, ddof=1)) / (mean * math.sqrt(n)) if n >= 2 else math.nan
    return {"strouhal_zero_crossing": st, "strouhal_standard_error": float(error),
            "shedding_cycles": n}


def window_mean_uncertainty(t: ArrayLike, signal: ArrayLike,
                            window: Sequence[float] | None = None) -> dict[str, float]:
    """A window mean of a correlated series and its standard error.

    Successive samples of a force or a displacement are not independent, so s/√N understates
    how far a window mean would move in another window. With the sample autocorrelation ρ_k
    of the (evenly sampled) window, the integrated correlation time (Sokal 1997, "Monte Carlo
    methods in statistical mechanics", eq. 2.20 and 2.21)

        τ_int = Δt (½ + Σ_{k=1}^{K} ρ_k)

    gives var(mean) = 2 τ_int s² / T over a window of length T = N Δt. The sum stops at K,
    the last lag before ρ first falls to zero or below (a first-zero-crossing cut), where the
    estimate of ρ_k turns to noise. Returned:

    * ``mean`` and ``standard_error`` (s √(2 τ_int / T));
    * ``correlation_time_s`` (τ_int) and ``independent_samples`` (T / (2 τ_int)).

    The estimate comes from the window alone, so it is biased low when the window holds few
    correlation times. Over 400 AR(1) windows of 2000 samples each, the window means fell a
    spread of 1.0, 1.06, 1.09, 1.14, 1.4 and 1.85 standard errors from zero where the median
    estimated ``independent_samples`` was 223, 55, 34, 24, 15 and 9. Below about 30, read the
    error as a lower bound (:data:`FEW_INDEPENDENT_SAMPLES`). A quasi-periodic series (a slow
    wander of period P) is cut near its quarter period, τ_int ≈ P/2π, so a window of under a
    period or two gives an order of magnitude only. Raises ValueError for an unevenly sampled
    window (spacing varying by more than 1 %), since ρ_k is taken over lags k Δt.
    """
    t_w, y, _t0, _t1 = _windowed(t, signal, window)
    steps = np.diff(t_w)
    dt = float(np.mean(steps))
    if not dt > 0.0 or float(np.max(np.abs(steps - dt))) > 0.01 * dt:
        raise ValueError("window_mean_uncertainty needs evenly sampled times (spacing within "
                         f"1 %), got spacings from {np.min(steps):.3g} to {np.max(steps):.3g} s")
    n = y.size
    mean = float(y.mean())
    deviation = y - mean
    variance = float(np.dot(deviation, deviation)) / n
    if float(np.ptp(y)) <= 1e-12 * float(np.max(np.abs(y))):  # constant to round-off
        return {"mean": mean, "standard_error": 0.0, "correlation_time_s": 0.5 * dt,
                "independent_samples": float(n)}
    padded = np.fft.rfft(deviation, 2 * n)  # zero-padded: the linear, not circular, correlation
    rho = np.fft.irfft(padded * np.conj(padded))[:n] / (n * variance)
    # Some lag always reaches zero: the deviations sum to zero, so ρ_0 + 2 Σ_{k≥1} ρ_k = 0
    # and Σ_{k≥1} ρ_k = -½.
    last = int(np.flatnonzero(rho[1:] <= 0.0)[0])
    tau = dt * (0.5 + float(np.sum(rho[1:last + 1])))
    span = n * dt
    sample_std = math.sqrt(variance * n / (n - 1))
    return {"mean": mean, "standard_error": sample_std * math.sqrt(2.0 * tau / span),
            "correlation_time_s": tau, "independent_samples": span / (2.0 * tau)}


def body_metrics(t: ArrayLike, fx: ArrayLike, fy: ArrayLike, rho: float, speed: float,
                 area: float, diameter: float,
                 window: Sequence[float] | None = None) -> dict[str, float | int | list[float]]:
    """Drag, lift and shedding metrics of a body from its force history.

    With C_D = F_x/(½ρU²A) and C_L = F_y/(½ρU²A) (:func:`force_coefficient`), over the
    analysis window (:func:`analysis_window`):

    * ``cd_mean``, ``cd_rms``: mean and std of C_D;
    * ``cl_mean``, ``cl_rms``, ``cl_amplitude``: :func:`lift_statistics` of C_L;
    * ``shedding_frequency_hz``, ``spectrum_peak_quality``: :func:`dominant_frequency` of C_L
      (lift oscillates at the shedding frequency, drag at twice it);
    * ``strouhal``: St = f D / U (:func:`strouhal_number`);
    * ``strouhal_zero_crossing``, ``strouhal_standard_error``, ``shedding_cycles``:
      :func:`crossing_strouhal`, a check on ``strouhal`` and how many cycles it rests on;
    * ``fx_mean_n``, ``fy_mean_n``: mean F_x and F_y (drag and lift); ``fy_amplitude_n``:
      (max F_y − min F_y)/2, in the force's units;
    * ``analysis_window_s``: [t0, t1].

    All values are plain Python floats (nan where the lift is constant) or, for the count
    ``shedding_cycles``, an int, so the dict is
    JSON-serialisable as it stands.

    The lift's rms, amplitude, spectrum and the lift-force amplitude are taken after a low-pass
    at St = f D/U = :data:`STROUHAL_CUTOFF` (1.0). A weakly compressible solver carries acoustic
    pressure waves at frequencies of order c0/L, ten or more times the shedding frequency
    (St ≈ 0.2, and its harmonics up to St 1); left in, they set the peak-to-peak and can win
    the spectrum. The unfiltered values are kept as ``cl_rms_raw`` and ``cl_amplitude_raw``.
    Means are unaffected by the filter.
    """
    t = np.asarray(t, dtype=float)
    fx = np.asarray(fx, dtype=float)
    fy = np.asarray(fy, dtype=float)
    t0, t1 = analysis_window(t, window)
    span = (t0, t1)
    cd = np.asarray(force_coefficient(fx, rho, speed, area))
    cl = np.asarray(force_coefficient(fy, rho, speed, area))
    _, cd_in, _, _ = _windowed(t, cd, span)
    _, fx_in, _, _ = _windowed(t, fx, span)
    _, fy_raw_in, _, _ = _windowed(t, fy, span)
    order = np.argsort(t, kind="stable")
    cutoff = STROUHAL_CUTOFF * speed / diameter
    t_f, cl_f = lowpass(t[order], cl[order], cutoff)
    _, fy_f = lowpass(t[order], fy[order], cutoff)
    _, fy_in, _, _ = _windowed(t_f, fy_f, span)
    raw = lift_statistics(t, cl, span)
    lift = lift_statistics(t_f, cl_f, span)
    frequency, quality = dominant_frequency(t_f, cl_f, span, cutoff)
    return {
        "cd_mean": float(np.mean(cd_in)),
        "cd_rms": float(np.std(cd_in)),
        "cl_mean": raw["cl_mean"],
        "cl_rms": lift["cl_rms"],
        "cl_amplitude": lift["cl_amplitude"],
        "cl_rms_raw": raw["cl_rms"],
        "cl_amplitude_raw": raw["cl_amplitude"],
        "strouhal": strouhal_number(frequency, diameter, speed),
        "shedding_frequency_hz": frequency,
        "spectrum_peak_quality": quality,
        "lowpass_strouhal": STROUHAL_CUTOFF,
        "fx_mean_n": float(np.mean(fx_in)),
        "fy_mean_n": float(np.mean(fy_raw_in)),
        "fy_amplitude_n": float(0.5 * (np.max(fy_in) - np.min(fy_in))),
        **_filtered_crossing_strouhal(t_f, cl_f, diameter, speed, span),
        "analysis_window_s": [float(t0), float(t1)],
    }


def solid_blockage(blockage: float) -> float:
    """Solid blockage ε_s = (π²/12) β² of a circular cylinder, β = D/H.

    A cylinder of radius a = D/2 in a uniform stream U is, outside it, the stream plus a doublet
    of strength μ = U a² (complex potential w = U z + μ/z). Repeated every H across the flow (a
    periodic domain), or on the centre line between slip walls H apart, the doublet has images
    of the same sign at z = i n H, n = ±1, ±2, ...; each induces u − i v = −μ/(z − i n H)²,
    which at the centre is u = μ/(n H)², so the sum is 2 μ/H² Σ 1/n² = π² μ/(3 H²), and
    relative to U,
    ε_s = π² a²/(3 H²) = (π²/12) β², to first order (the images' own distortion of the body is
    of order β⁴). This is the image construction of Glauert (1933) and Allen & Vincenti (1944).
    """
    return math.pi ** 2 / 12.0 * float(blockage) ** 2


def wake_blockage(cd: float, blockage: float) -> float:
    """Wake blockage ε_w = C_D β / 4.

    The wake's momentum deficit is a volume-flux deficit Q with drag F = ρ U Q, so per unit
    span Q = C_D U D / 2. Represented by a source Q at the body, in a channel H wide (or a
    periodic row of sources H apart), it sends ± Q/(2H) far down- and upstream. Holding the
    upstream speed at U (the tunnel's reference, here the inflow's) adds Q/(2H) at the body:
    ε_w = Q/(2 H U) = C_D β / 4, the source model of Allen & Vincenti (1944) for a 2D body.
    The inflow here is a finite distance L upstream, not at infinity; its mirror image of the
    source raises ε_w by coth(2π L/H), 1.01 for the cylinder cases (L = 8 D, H = 20 D) and
    1.04 at H = 25 D, which is left out.
    """
    return 0.25 * float(cd) * float(blockage)


def wake_buoyancy_drag(cd: float, blockage: float) -> float:
    """Drag coefficient added by the wake's images, ΔC_D = ε_s C_D (:func:`solid_blockage`).

    The images of the wake source Q (:func:`wake_blockage`) accelerate the stream along the body:
    the periodic row less the body's own source gives, on the axis, u = (Q/2H) coth(π x/H) −
    Q/(2π x) ≈ π Q x/(6 H²), so du/dx = π Q/(6 H²). The pressure gradient −ρ U du/dx pushes a
    body with its added mass (Taylor 1928: 2 π a² per span for a circle) downstream with
    ΔF = 2 π a² ρ U du/dx; with Q = C_D U a this is ΔC_D = ΔF/(ρ U² a) = (π²/12) β² C_D.
    Allen & Vincenti's C_D = C_Du (1 − 3 ε_s − 2 ε_w) is this term plus the dynamic pressure's
    2 ε, to first order.
    """
    return solid_blockage(blockage) * float(cd)


def blockage_corrected(cd_mean: float, cl_amplitude: float, strouhal: float,
                       blockage: float) -> dict[str, float]:
    """Coefficients referred to an unconfined stream: U_c = U (1 + ε), ε = ε_s + ε_w.

    With ε from :func:`solid_blockage` and :func:`wake_blockage` (C_D the measured mean), the
    body sees U_c instead of U, so St_c = St U/U_c and C_L,c = C_L (U/U_c)²; the drag also loses
    the images' push, C_D,c = (C_D − ΔC_D)(U/U_c)² with ΔC_D from :func:`wake_buoyancy_drag`.
    The lift amplitude's correction is the dynamic pressure's alone: the shed vortices' images
    are not modelled. No empty-tunnel gradient enters: the domains here have no wall boundary
    layers across the flow. Returns ``cd_mean``, ``cl_amplitude``, ``strouhal``, ``epsilon``
    and ``blockage`` (nan in, nan out).
    """
    epsilon = solid_blockage(blockage) + wake_blockage(cd_mean, blockage)
    ratio = 1.0 + epsilon
    drag = float(cd_mean) - wake_buoyancy_drag(cd_mean, blockage)
    return {"cd_mean": drag / ratio ** 2,
            "cl_amplitude": float(cl_amplitude) / ratio ** 2,
            "strouhal": float(strouhal) / ratio, "epsilon": epsilon, "blockage": float(blockage)}


def poiseuille_startup_velocity(y: ArrayLike, t: float, body_force: float, nu: float,
                                width: float, terms: int = 200) -> np.ndarray:
    """Start-up plane Poiseuille flow driven by a body force between walls at y = 0 and y = L.

    Series solution of ∂v/∂t = ν ∂²v/∂y² + F with v(0, t) = v(L, t) = 0 and v(y, 0) = 0, as
    used for SPH validation by Morris, Fox & Zhu (1997), J. Comput. Phys. 136, 214–226:

        v_x(y, t) = F/(2ν) · y (L − y)
                    − Σ_{n=0}^{terms−1} 4 F L² / (ν π³ (2n+1)³) · sin((2n+1) π y / L)
                                        · exp(−(2n+1)² π² ν t / L²)

    The first term is the steady parabola (maximum F L²/(8ν) at mid-channel); the series is
    its odd-mode Fourier sine expansion decaying in time, so at t = 0 they cancel up to the
    truncation error (about 10⁻⁶ of the maximum for 200 terms). ``y`` may be any array.
    """
    if width <= 0.0 or nu <= 0.0:
        raise ValueError(f"width and nu must be positive, got width={width}, nu={nu}")
    if terms < 1:
        raise ValueError(f"terms must be at least 1, got {terms}")
    y = np.asarray(y, dtype=float)
    L = float(width)
    F = float(body_force)
    steady = F / (2.0 * nu) * y * (L - y)
    m = (2.0 * np.arange(terms) + 1.0).reshape((terms,) + (1,) * y.ndim)
    modes = (4.0 * F * L**2 / (nu * np.pi**3 * m**3) * np.sin(m * np.pi * y / L)
             * np.exp(-(m**2) * np.pi**2 * nu * float(t) / L**2))
    return steady - np.sum(modes, axis=0)


def relative_l2_error(numerical: ArrayLike, exact: ArrayLike) -> float:
    """Relative L2 error ‖numerical − exact‖₂ / ‖exact‖₂ (discrete 2-norm over all entries)."""
    numerical = np.asarray(numerical, dtype=float)
    exact = np.asarray(exact, dtype=float)
    if numerical.shape != exact.shape:
        raise ValueError(f"shapes differ: {numerical.shape} and {exact.shape}")
    norm = float(np.linalg.norm(exact.ravel()))
    if norm == 0.0:
        raise ValueError("the exact solution is identically zero; the relative error is "
                         "undefined")
    return float(np.linalg.norm((numerical - exact).ravel()) / norm)


def richardson_extrapolation(coarse: float, medium: float, fine: float,
                             refinement: float = 2.0) -> dict[str, float]:
    """The converged value that three solutions at spacings h, h/r and h/r² point to.

    With the steps e₁ = medium − coarse and e₂ = fine − medium, a monotone error C·hᵖ has
    e₂/e₁ = r⁻ᵖ, so the observed order is p = ln(e₁/e₂)/ln r and the limit is
    fine + e₂ · (e₂/e₁)/(1 − e₂/e₁) (Richardson 1911; Roache 1998, *Verification and
    Validation in Computational Science and Engineering*, ch. 5). Only defined where the steps
    shrink without changing sign (0 < e₂/e₁ < 1); otherwise the order and limit are NaN.
    Returns ``step_ratio`` (e₂/e₁), ``order`` and ``limit``."""
    coarse_step, fine_step = medium - coarse, fine - medium
    ratio = fine_step / coarse_step if coarse_step != 0.0 else math.nan
    if not 0.0 < ratio < 1.0:
        return {"step_ratio": ratio, "order": math.nan, "limit": math.nan}
    return {"step_ratio": ratio, "order": math.log(1.0 / ratio) / math.log(refinement),
            "limit": fine + fine_step * ratio / (1.0 - ratio)}


def first_order_limit(coarse: float, fine: float, coarse_per_d: float,
                      fine_per_d: float) -> float:
    """The converged value that two solutions at D/dp = ``coarse_per_d`` and ``fine_per_d``
    point to if their error is of first order, C·dp: fine + (fine − coarse) · dp_f/(dp_c − dp_f)
    (Richardson extrapolation with the order taken as 1; Roache 1998, ch. 5)."""
    dp_coarse, dp_fine = 1.0 / coarse_per_d, 1.0 / fine_per_d
    return fine + (fine - coarse) * dp_fine / (dp_coarse - dp_fine)
