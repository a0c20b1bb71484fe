"""coupling.momentum_balance: the box's momentum flux from particle fields (2D)."""

from __future__ import annotations

import numpy as np
import pytest

from coupling.momentum_balance import box_momentum_flux

DP, HALF = 0.01, 0.1


def lattice(half_extent: float = 0.2) -> np.ndarray:
    """Particles on a square lattice through the origin, spacing DP."""
    k = np.arange(-round(half_extent / DP), round(half_extent / DP) + 1) * DP
    x, y = np.meshgrid(k, k)
    return np.column_stack([x.ravel(), y.ravel()])


def flux(position, velocity, pressure, nu=0.0):
    # 20 points a side at the lattice's midpoints, so that the Shepard means are exact for
    # linear fields and off by one constant for quadratic ones
    return box_momentum_flux(position, velocity, pressure, np.full(len(position), DP * DP),
                             2.0 * DP, nu, np.zeros(2), HALF, 0.5 * DP, points_per_side=20)


def test_a_pressure_gradient_gives_its_force_on_the_box():
    """p = -G x in a uniform stream: the pressure part is G (2a)^2 and nothing convects."""
    x = lattice()
    speed, gradient = 0.3, 2.0
    parts = flux(x, np.tile([speed, 0.0], (len(x), 1)), -gradient * x[:, 0])
    assert parts["pressure"] == pytest.approx(gradient * (2 * HALF) ** 2, rel=1e-10)
    assert parts["convective"] == pytest.approx(0.0, abs=1e-12)
    assert parts["viscous"] == 0.0


def test_the_viscous_flux_of_a_parabolic_profile():
    """u_x = S y^2 at rest pressure: ν ∮ ∂u_x/∂n ds = 8 ν S a^2 (top and bottom), and the
    convective flux through the sides cancels."""
    x = lattice()
    shear, nu = 3.0, 1e-3
    velocity = np.column_stack([shear * x[:, 1] ** 2, np.zeros(len(x))])
    parts = flux(x, velocity, np.zeros(len(x)), nu)
    assert parts["viscous"] == pytest.approx(8.0 * nu * shear * HALF**2, rel=1e-9)
    assert parts["convective"] == pytest.approx(0.0, abs=1e-12)
    assert parts["total"] == pytest.approx(parts["viscous"], rel=1e-12)


def test_a_box_beyond_the_fluid_is_refused():
    x = lattice(0.05)
    with pytest.raises(ValueError, match="no fluid particle within 2h"):
        flux(x, np.zeros_like(x), np.zeros(len(x)))


def test_a_box_within_2h_of_the_body_is_refused(tmp_path):
    """run_momentum_balance names the half-width, the 2h and the smallest box allowed."""
    import json

    import h5py

    from coupling.momentum_balance import run_momentum_balance

    x = lattice()
    with h5py.File(tmp_path / "checkpoint.h5", "w") as f:
        for name, data in {"kind": np.zeros(len(x), np.int8), "position": x,
                           "velocity": np.zeros_like(x), "pressure": np.zeros(len(x)),
                           "mass": np.ones(len(x)), "density": np.ones(len(x))}.items():
            f.create_dataset(name, data=data)
    summary = {"config": {"fluid": {"background_pressure": 0.0, "rho0": 1000.0,
                                    "h_factor": 2.0, "dp": DP, "nu": 1e-3},
                          "bodies": {"cylinder": {"center": [0.0, 0.0], "diameter": 0.1}}},
               "metrics": {"bodies": {"cylinder": {"cd_mean": 1.0, "reference_speed_m_s": 1.0,
                                                   "reference_area": 0.1}}}}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(ValueError, match=r"--half-width 0.06 m .* use at least 0.09 m"):
        run_momentum_balance(tmp_path, 0.06)
    assert run_momentum_balance(tmp_path, HALF)["total"] == pytest.approx(0.0, abs=1e-12)
