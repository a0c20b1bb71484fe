"""A body in prescribed motion: the kinematics, and the added mass of a cylinder oscillating in
still water against potential theory (Ca = 1 for a circle; target within 10 %)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fluid.bodies import ramped_oscillation
from tests.conftest import CASES, sphfsi


@pytest.mark.parametrize("t", [0.0, 0.3, 0.99, 1.0, 1.7])
def test_ramped_oscillation_derivatives(t):
    amplitude, period, ramp = np.array([0.02, -0.01]), 0.8, 1.0
    eps = 1e-6

    def d(time):
        return ramped_oscillation(time, amplitude, period, ramp)[0]

    _, v, a = ramped_oscillation(t, amplitude, period, ramp)
    if 0.0 < t and abs(t - ramp) > 2 * eps:
        np.testing.assert_allclose(v, (d(t + eps) - d(t - eps)) / (2 * eps), atol=1e-8)
        np.testing.assert_allclose(a, (d(t + eps) - 2 * d(t) + d(t - eps)) / eps**2, atol=2e-4)
    if t == 0.0:
        assert np.all(d(0.0) == 0.0) and np.all(v == 0.0)


def added_mass(out, *sets):
    args = ["run", str(CASES / "oscillating-cylinder"), "--out", str(out), "--force"]
    for s in sets:
        args += ["--set", s]
    sphfsi(*args, check=True)
    return json.loads((out / "summary.json").read_text())["metrics"]["bodies"]["cylinder"]


def test_added_mass_coarse(tmp_path):
    """D/10, one period after the ramp (measured 0.951 over two periods at D/10)."""
    body = added_mass(tmp_path / "osc", "fluid.dp=0.01", "time.end=3.0",
                      "metrics.analysis_window=[2.0,3.0]")
    assert body["keulegan_carpenter"] == pytest.approx(0.2 * np.pi)
    assert abs(body["added_mass_coefficient"] - 1.0) < 0.10
    assert abs(body["damping_coefficient"]) < 0.2


@pytest.mark.validate
def test_added_mass_production():
    from tests.test_validation_flow import VALIDATION_OUT

    body = added_mass(VALIDATION_OUT / "oscillating-cylinder")
    assert abs(body["added_mass_coefficient"] - 1.0) < 0.10
