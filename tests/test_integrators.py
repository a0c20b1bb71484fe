"""Each integrator's order of accuracy on an ODE with a known solution.

The test problem runs through the same ``step(state, evaluate, dt)`` interface as the SPH: a
damped oscillator a = −ω²x − c v (a velocity-dependent force, like viscosity) and a density that
decays as dρ/dt = −λρ. Halving Δt must divide the error by 2^p, with p the scheme's order:
all four are second order. Verlet's Euler step every N_s steps resets the two interleaved time
levels; its error constant is larger than the plain leapfrog's, but the observed order stays 2
(measured: 1.83, 1.99, 2.01 for Δt = 0.02 … 0.0025).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fluid.integrators import INTEGRATORS, make_integrator

OMEGA = 2.0
DAMPING = 0.3
DECAY = 0.7
T_END = 3.0


class _Rates:
    def __init__(self, n, dim):
        self.acceleration = np.zeros((n, dim))
        self.density_rate = np.zeros(n)
        self.xsph_velocity = np.zeros((n, dim))


class _State:
    def __init__(self):
        self.position = np.array([[1.0, 0.0]])
        self.velocity = np.array([[0.0, 0.5]])
        self.density = np.array([1000.0])
        self.kind = np.zeros(1, dtype=np.int8)
        self.rates = _Rates(1, 2)


def _evaluate(state):
    state.rates.acceleration[:] = -OMEGA**2 * state.position - DAMPING * state.velocity
    state.rates.density_rate[:] = -DECAY * state.density


def _exact(t):
    wd = math.sqrt(OMEGA**2 - 0.25 * DAMPING**2)
    decay = math.exp(-0.5 * DAMPING * t)

    def solve(x0, v0):
        a = x0
        b = (v0 + 0.5 * DAMPING * x0) / wd
        x = decay * (a * math.cos(wd * t) + b * math.sin(wd * t))
        v = decay * (
            -0.5 * DAMPING * (a * math.cos(wd * t) + b * math.sin(wd * t))
            + wd * (-a * math.sin(wd * t) + b * math.cos(wd * t))
        )
        return x, v

    x1, v1 = solve(1.0, 0.0)
    x2, v2 = solve(0.0, 0.5)
    return np.array([x1, x2]), np.array([v1, v2]), 1000.0 * math.exp(-DECAY * t)


def _error(name, dt, euler_interval=40):
    integrator = make_integrator(name, 0.0, euler_interval)
    state = _State()
    _evaluate(state)
    steps = int(round(T_END / dt))
    for _ in range(steps):
        integrator.step(state, _evaluate, dt)
    x, v, rho = _exact(steps * dt)
    return max(
        np.max(np.abs(state.position[0] - x)),
        np.max(np.abs(state.velocity[0] - v)),
        abs(state.density[0] - rho) / 1000.0,
    )


EXPECTED_ORDER = {"symplectic": 2, "predictor_corrector": 2, "beeman": 2, "verlet": 2}


@pytest.mark.parametrize("name", sorted(INTEGRATORS))
def test_order_of_accuracy(name):
    dts = [0.02, 0.01, 0.005, 0.0025]
    errors = [_error(name, dt) for dt in dts]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(len(dts) - 1)]
    expected = EXPECTED_ORDER[name]
    assert orders[-1] == pytest.approx(expected, abs=0.25), (errors, orders)
    assert errors[-1] < 1e-2


def test_verlet_euler_restarts_cost_accuracy_not_order():
    """The Euler restarts raise Verlet's error over the plain leapfrog (N_s → ∞), at the same
    order: a measurable price of damping the odd–even decoupling."""
    dt = 0.005
    with_restarts = _error("verlet", dt, euler_interval=40)
    leapfrog = _error("verlet", dt, euler_interval=10**9)
    assert with_restarts > 2.0 * leapfrog
    errors = [_error("verlet", d, euler_interval=10**9) for d in (0.01, 0.005, 0.0025)]
    assert math.log2(errors[-2] / errors[-1]) == pytest.approx(2.0, abs=0.1)


def test_evaluations_per_step():
    assert {n: c.evaluations_per_step for n, c in INTEGRATORS.items()} == {
        "beeman": 1, "symplectic": 2, "verlet": 1, "predictor_corrector": 2}
