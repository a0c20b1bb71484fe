"""Smoothing kernels: normalisation, partition of unity, gradient, compact support."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from fluid.kernels import (
    CUBIC_SPLINE,
    WENDLAND_C2,
    kernel_dw_dr,
    kernel_normalisation,
    kernel_w,
)

KERNELS = [CUBIC_SPLINE, WENDLAND_C2]


@njit
def _w(kernel_id, q, alpha):
    return kernel_w(kernel_id, q, alpha)


@njit
def _dw(kernel_id, q, h, alpha):
    return kernel_dw_dr(kernel_id, q, h, alpha)


def _integrate_radial(kernel_id: int, h: float, dim: int) -> float:
    """∫ W dV by a fine radial quadrature (2πr dr in 2D, 4πr² dr in 3D)."""
    alpha = kernel_normalisation(kernel_id, h, dim)
    r = np.linspace(0.0, 2.0 * h, 200001)
    w = np.array([_w(kernel_id, x / h, alpha) for x in r])
    shell = 2 * np.pi * r if dim == 2 else 4 * np.pi * r**2
    return float(np.trapz(w * shell, r))


@pytest.mark.parametrize("kernel_id", KERNELS)
@pytest.mark.parametrize("dim", [2, 3])
def test_normalisation(kernel_id, dim):
    assert _integrate_radial(kernel_id, 0.013, dim) == pytest.approx(1.0, abs=1e-8)


def test_cubic_spline_1d_normalisation():
    alpha = kernel_normalisation(CUBIC_SPLINE, 0.5, 1)
    x = np.linspace(-1.0, 1.0, 200001)
    w = np.array([_w(CUBIC_SPLINE, abs(v) / 0.5, alpha) for v in x])
    assert np.trapz(w, x) == pytest.approx(1.0, abs=1e-8)


@pytest.mark.parametrize("kernel_id", KERNELS)
@pytest.mark.parametrize("dim", [2, 3])
def test_partition_of_unity_on_lattice(kernel_id, dim):
    """Σ_b W(x - x_b) dp^dim ≈ 1 at any point inside a regular lattice with h = 1.3 dp."""
    dp = 0.1
    h = 1.3 * dp
    alpha = kernel_normalisation(kernel_id, h, dim)
    axis = np.arange(-6, 7) * dp
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    points = np.stack([g.ravel() for g in grids], axis=1)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.uniform(-0.5 * dp, 0.5 * dp, dim)
        r = np.linalg.norm(points - x, axis=1)
        total = sum(_w(kernel_id, v / h, alpha) for v in r) * dp**dim
        assert total == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("kernel_id", KERNELS)
def test_gradient_matches_finite_differences(kernel_id):
    h = 0.02
    alpha = kernel_normalisation(kernel_id, h, 3)
    eps = 1e-7
    for q in np.linspace(0.05, 1.95, 39):
        r = q * h
        fd = (_w(kernel_id, (r + eps) / h, alpha) - _w(kernel_id, (r - eps) / h, alpha)) / (2 * eps)
        assert _dw(kernel_id, q, h, alpha) == pytest.approx(fd, rel=1e-5, abs=1e-6 * alpha / h)


@pytest.mark.parametrize("kernel_id", KERNELS)
def test_compact_support(kernel_id):
    h = 0.01
    alpha = kernel_normalisation(kernel_id, h, 2)
    for q in (2.0, 2.0001, 3.0, 10.0):
        assert _w(kernel_id, q, alpha) == 0.0
        assert _dw(kernel_id, q, h, alpha) == 0.0
    # Continuous to zero at the edge, positive inside, decreasing.
    assert 0.0 < _w(kernel_id, 1.999, alpha) < 1e-6 * alpha
    values = [_w(kernel_id, q, alpha) for q in np.linspace(0, 2, 50)]
    assert np.all(np.diff(values) <= 0.0)


def test_cubic_spline_values():
    """Paper eq. (4): W(0) = α_D, W(q=1) = α_D/4."""
    alpha = kernel_normalisation(CUBIC_SPLINE, 1.0, 2)
    assert alpha == pytest.approx(10.0 / (7.0 * np.pi))
    assert _w(CUBIC_SPLINE, 0.0, alpha) == pytest.approx(alpha)
    assert _w(CUBIC_SPLINE, 1.0, alpha) == pytest.approx(0.25 * alpha)
