"""The Taylor–Green vortex: the scheme's own dissipation, against the analytic decay.

u = U sin(kx) cos(ky), v = −U cos(kx) sin(ky), p = ρU²/4 (cos 2kx + cos 2ky), with k = 2π/L in a
periodic square of side L, solves the 2D Navier–Stokes equations exactly. Its kinetic energy
decays as E(t) = E0 exp(−4νk²t) (Taylor & Green 1937). A scheme that dissipates more than the
physical ν decays faster; the effective viscosity is ν_eff = −ln(E(t)/E0) / (4k²t).

Here Re = UL/ν = 100 (a vortex Reynolds number U (L/2)/ν of 50) and L = 40 dp, so that each vortex
(L/2 across) has 20 particles, as the cylinder of the Re 100 case at D/20 has. This is the
measurement behind the weak shedding of the Re 100 and Re 200 cylinders with their first scheme
(tests/test_validation_flow.py), the first row below; the cylinder cases' scheme now is
CYLINDER_SCHEME, measured at the Re 200 cylinder's own cell Reynolds number in
test_taylor_green_damping_at_the_re200_cylinder_resolution.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fluid.equations import tait_coefficient, tait_density
from fluid.geometry import lattice
from fluid.particles import Particles
from fluid.simulation import SchemeParameters, Simulation

SIDE = 0.1
PER_SIDE = 40
SPEED = 1.0
NU = 1.0e-3
RHO0 = 1000.0
C0 = 10.0 * SPEED
END = 0.1                      # at NU, 4νk²t = 1.58: the energy falls to a fifth
#: the cylinder cases' background pressure, 1.5 ρU² (cases/cylinder-re100)
BACKGROUND = 1500.0
#: ν_eff within 10 % of ν; the Re 200 damping test uses it the other way, as the least excess
#: that counts as a damping the Re 200 case cannot neglect
TARGET = 0.10


def taylor_green_acceleration(position: np.ndarray, nu: float) -> np.ndarray:
    r"""Dv/Dt of the Taylor–Green vortex at t = 0 (U = SPEED, k = 2π/SIDE):
    :math:`-∇p/ρ + ν∇^2 v = \frac{U^2 k}{2}(\sin 2kx, \sin 2ky) - 2νk^2 v`."""
    k = 2.0 * math.pi / SIDE
    x, y = position[:, 0], position[:, 1]
    return (0.5 * SPEED**2 * k * np.stack([np.sin(2 * k * x), np.sin(2 * k * y)], 1)
            - 2.0 * nu * k * k * taylor_green_velocity(position))


def taylor_green_velocity(position: np.ndarray) -> np.ndarray:
    """u = U sin(kx) cos(ky), v = −U cos(kx) sin(ky)."""
    k = 2.0 * math.pi / SIDE
    x, y = position[:, 0], position[:, 1]
    return SPEED * np.stack([np.sin(k * x) * np.cos(k * y), -np.cos(k * x) * np.sin(k * y)], 1)


def taylor_green_simulation(per_side: int = PER_SIDE, nu: float = NU, **scheme) -> Simulation:
    """The vortex at t = 0 on a lattice (Verlet, the cylinder cases' integrator)."""
    dp = SIDE / per_side
    k = 2.0 * math.pi / SIDE
    pos = lattice(np.zeros(2), np.array([SIDE, SIDE]), dp)
    x, y = pos[:, 0], pos[:, 1]
    gauge = RHO0 * SPEED**2 / 4.0 * (np.cos(2 * k * x) + np.cos(2 * k * y))
    b = tait_coefficient(C0, RHO0, 7.0)
    density = np.array([tait_density(p, RHO0, b, 7.0) for p in gauge])
    n = len(x)
    particles = Particles(position=pos, velocity=taylor_green_velocity(pos), density=density,
                          pressure=gauge + scheme.get("background_pressure", 0.0),
                          mass=np.full(n, RHO0 * dp * dp), kind=np.zeros(n, dtype=np.int8))
    h_factor = scheme.pop("h_factor", 1.3)
    params = SchemeParameters(dp=dp, h=h_factor * dp, rho0=RHO0, c0=C0, gamma=7.0,
                              gravity=(0.0, 0.0), viscosity="laminar", nu=nu,
                              periodic=(True, True), integrator="verlet", **scheme)
    return Simulation(particles, params, np.zeros(2), np.array([SIDE, SIDE]))


def effective_viscosity(**scheme) -> float:
    """ν_eff of the scheme over [0, END]."""
    sim = taylor_green_simulation(**scheme)
    k = 2.0 * math.pi / SIDE

    def energy() -> float:
        v = sim.particles.velocity
        return 0.5 * float(np.sum(sim.particles.mass * np.sum(v * v, axis=1)))

    start = energy()
    sim.advance_to(END)
    return -math.log(energy() / start) / (4.0 * k * k * sim.time)


@pytest.mark.parametrize("per_side, bound", [(40, 0.03), (80, 0.015)])
def test_taylor_green_rates_on_the_lattice(per_side, bound):
    """Before any disorder, the SPH momentum rates of the vortex are the exact Dv/Dt (pressure
    gradient and Morris viscosity; relative L2 error measured: 9.3 %, 1.8 % and 0.93 % at 20,
    40 and 80 per side, first order or better). So the excess decay below comes from what the
    flow does to the particles, not from the operators. With the background pressure of the
    cylinder cases the error is 4.6 % and 2.7 % (at 40 and 80): P_b(1/ρ_a² + 1/ρ_b²) is
    not constant where the density varies, a bias of order P_b/(ρc0²) of the pressure force."""
    sim = taylor_green_simulation(per_side)
    sim.evaluate()
    exact = taylor_green_acceleration(sim.particles.position, NU)
    error = np.sqrt(np.mean(np.sum((sim.rates.acceleration - exact) ** 2, axis=1))
                    / np.mean(np.sum(exact**2, axis=1)))
    assert error < bound


@pytest.fixture(scope="module")
def measured() -> dict[str, float]:
    """ν_eff/ν of the cylinder cases' first scheme and of two remedies for particle disorder."""
    return {
        "cubic": effective_viscosity(background_pressure=BACKGROUND) / NU,
        "cubic+lind": effective_viscosity(background_pressure=BACKGROUND, shifting="lind") / NU,
        "wendland2+lind": effective_viscosity(background_pressure=BACKGROUND, shifting="lind",
                                              kernel="wendland_c2", h_factor=2.0) / NU,
    }


@pytest.mark.xfail(strict=True, reason=(
    "Measured (n = 40 per side, Re 100, Verlet, pb = 1.5 ρU², code of this commit): "
    "ν_eff/ν = {cubic} with the cylinder cases' first scheme (cubic spline, h = 1.3 dp, no "
    "shifting), {lind} with Lind shifting, {wendland} with the Wendland C2 kernel at h = 2 dp "
    "and Lind shifting; target within 10 %. Most of the excess is lost in one burst "
    "(t ≈ 0.01-0.04 s, a strain of order 1), when the initial lattice breaks up under the "
    "strain: with pb = 0 and no shifting, E/E_exact falls to 0.72 by t = 0.02 s and 0.29 by "
    "0.04 s, and the local decay rate afterwards is 1.1-1.4 ν (with shifting: 0.54 at 0.04 s, "
    "then 1.0-1.1 ν). "
    "Without shifting the excess does not fall with resolution (pb = 0, over the first 0.05 s: "
    "3.24 at n = 40, 3.28 at n = 80), so it is particle disorder, not truncation. "
    "Suspected link to the cylinders: their inflow arrives on a lattice and breaks up at the "
    "body, in the boundary layer and the shear layers, where the wake gets its energy."
).format(cubic="2.53", lind="1.72", wendland="1.23"))
@pytest.mark.parametrize("scheme", ["cubic", "wendland2+lind"])
def test_taylor_green_decays_at_the_physical_viscosity(measured, scheme):
    assert abs(measured[scheme] - 1.0) < TARGET, measured


def test_taylor_green_shifting_and_a_wider_kernel_cut_the_excess(measured):
    """The remedies for particle disorder cut the excess dissipation ν_eff − ν: each by at
    least a quarter (measured: 1.53 ν with the first scheme, 0.72 ν with Lind shifting, 0.23
    ν adding the Wendland C2 kernel at h = 2 dp, about 2.4 times the neighbours). So a
    vortical case pays for its default scheme in dissipation, and these are the switches that
    buy it back (fluid.shifting, fluid.kernel, fluid.h_factor)."""
    excess = {name: value - 1.0 for name, value in measured.items()}
    assert excess["cubic+lind"] < 0.75 * excess["cubic"], measured
    assert excess["wendland2+lind"] < 0.75 * excess["cubic+lind"], measured


#: The scheme the cylinder cases (cases/cylinder-re100, cylinder-re200) use now; their first
#: scheme was the tests' default above (cubic spline, h = 1.3 dp, no shifting)
CYLINDER_SCHEME = dict(background_pressure=BACKGROUND, kernel="wendland_c2", h_factor=2.0,
                       shifting="lind", density_diffusion="molteni", delta=0.1)
#: ν for a vortex Reynolds number U (L/2)/ν of 200, the Re 200 cylinder's U D/ν: with each
#: vortex 20 or 30 particles across, the cell Reynolds number U dp/ν is also the cylinder's at
#: D/20 and D/30 (10 and 6.7)
RE200_VORTEX_NU = SPEED * (SIDE / 2.0) / 200.0
#: After the initial lattice has broken up (the burst of the xfail above, t ≈ 0.01-0.04 s)
AFTER_BURST = 0.04


def total_and_late_effective_viscosity(per_side: int, nu: float,
                                       **scheme) -> tuple[float, float]:
    """ν_eff/ν over [0, END] and over [AFTER_BURST, END]."""
    sim = taylor_green_simulation(per_side, nu=nu, **scheme)
    k = 2.0 * math.pi / SIDE

    def energy() -> float:
        v = sim.particles.velocity
        return 0.5 * float(np.sum(sim.particles.mass * np.sum(v * v, axis=1)))

    start = energy()
    sim.advance_to(AFTER_BURST)
    middle, t_middle = energy(), sim.time
    sim.advance_to(END)
    end = energy()
    total = -math.log(end / start) / (4.0 * k * k * sim.time) / nu
    late = -math.log(end / middle) / (4.0 * k * k * (sim.time - t_middle)) / nu
    return total, late


def test_taylor_green_damping_at_the_re200_cylinder_resolution():
    """The cylinder cases' scheme on a vortex matched to the Re 200 cylinder at D/20 and
    D/30: 20 and 30 particles across each vortex (40 and 60 per side) at a vortex Reynolds
    number of 200 (RE200_VORTEX_NU), so at the cylinder's cell Reynolds numbers too. After
    the burst, the decay must exceed the physical ν by more than 10 % at 20 across (a damping
    the Re 200 case cannot neglect), and the excess must fall by at least a quarter from 20
    to 30 across (an excess of first order in dp falls by a third).

    Measured (code of the commit that adds this test): 1.356 and 1.216 ν after the burst (over
    0-0.1 s, 1.850 and 1.714); at 40 across 1.173 (1.634). The burst is over by 0.04 s: over
    0-0.02, 0.02-0.04, 0.04-0.07, 0.07-0.1, 0.1-0.15 and 0.15-0.2 s the rates are 2.81, 2.38,
    1.30, 1.41, 1.38 and 1.33 ν at 20 across and 2.55, 2.37, 1.23, 1.21, 1.18 and 1.17 ν at 30
    (both still easing a little over 0.1-0.2 s, so the late excesses may be some 0.02-0.04 ν
    lower later). The excess ν_eff − ν is 0.036, 0.032 and 0.035 U dp: close to a numerical
    viscosity of first order in dp, of about 0.034 U dp, at these cell Reynolds numbers (10,
    6.7, 5). Not at 1.25-2.5: at ν = 1e-3 (the Re 100 vortex of the tests above, cell Re 2.5,
    1.7 and 1.25) the same scheme gives 1.059 ν at 20 across, 1.043 at 30 and 1.042 at 40
    (0.024, 0.026 and 0.034 U dp). For the Re 200 cylinder (U = 1 m/s, ν = 5e-4) 0.034 U dp is
    0.34 ν at D/20 and 0.23 ν at D/30: an effective Reynolds number of about 149 and 163, still
    some 18 % short of 200 at D/30. The lift grows with Re (tests/test_validation_flow.py, the
    D/30 run): the published Cl amplitude bands' midpoints (0.295 at Re 100, 0.625 at Re 200)
    give roughly 0.0033 per unit of Re, which would put about 0.05 of the +0.23 Cl step from
    D/20 to D/30 on this damping. That slope is a secant for an unconfined stream, so the share
    is rough. For Cd the same kind of secant points the other way (about −0.01 from D/20 to
    D/30, against +0.13 measured); St's change (−0.002) is within the windows' sampling, the
    secant's +0.004 not seen. The under-resolved boundary and shear layers are the other
    suspect; the two overlap (a thicker layer sheds weaker vortices), and 0.034 U dp is a lower
    bound if the wake's particles disorder more than this vortex's."""
    coarse = total_and_late_effective_viscosity(40, RE200_VORTEX_NU, **CYLINDER_SCHEME)
    fine = total_and_late_effective_viscosity(60, RE200_VORTEX_NU, **CYLINDER_SCHEME)
    assert coarse[1] - 1.0 > TARGET, (coarse, fine)
    assert fine[1] - 1.0 < 0.75 * (coarse[1] - 1.0), (coarse, fine)


def test_taylor_green_stronger_shifting_not_less_diffusion_cuts_the_re200_damping():
    """Which of the cylinder scheme's switches lowers its damping, on the vortex of the test
    above at 20 across (40 per side), the Re 200 cylinder at D/20: doubling the shifting
    coefficient (fluid.shifting_coefficient 2 → 4) must cut the late excess ν_eff − ν by at
    least a quarter, and halving the density diffusion (fluid.delta 0.1 → 0.05) must change
    it by less than a quarter. So a less dissipative Re 200 run at D/20 is one with stronger
    shifting or a wider kernel, not less density diffusion.

    Measured (code of the commit that adds this test; late ν_eff/ν, 0.04-0.1 s): the scheme
    1.356; δ = 0.05, 1.339; A = 4, 1.210 (a cut of 41 %; at 30 across only 20 %, 1.172
    against 1.216, which would miss this quarter); A = 1, 1.380; no shifting, 1.410 (so
    shifting does not carry the damping; more of it lowers it); cfl 0.1, 1.357 (not the time
    step); h = 2.5 dp, 1.197 (a cut of 45 %; 1.122 at 30 across, 44 %). The background
    pressure: at P_b = 0, 375 and 750 Pa against 1500, 1.264, 1.354 and 1.285 at 20 across
    (not monotonic: a scatter of up to 0.09 ν, this single realisation's noise, the size of
    the A = 4 assertion's margin of 0.057) and 1.127, 1.147 and 1.185 against 1.216 at 30
    across (lower at lower P_b), so P_b carries part of the damping too; lowering it is the
    DFG decision's (README), not tested here."""
    late = {name: total_and_late_effective_viscosity(
        40, RE200_VORTEX_NU, **{**CYLINDER_SCHEME, **change})[1] - 1.0
        for name, change in {"scheme": {}, "delta 0.05": {"delta": 0.05},
                             "shifting 4": {"shifting_coefficient": 4.0}}.items()}
    assert late["shifting 4"] < 0.75 * late["scheme"], late
    assert abs(late["delta 0.05"] - late["scheme"]) < 0.25 * late["scheme"], late
