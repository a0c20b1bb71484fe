"""Smoothing kernels W(r, h) and their radial derivatives.

Both kernels have compact support 2h (q = r/h ≤ 2), so the neighbour search is the same for both.
Each kernel is a pair of scalar ``@njit(inline="always")`` functions, ``w`` and ``dw_dr``, that take
q, h and the dimension-dependent normalisation α_D. The pair loop chooses a kernel by a literal
integer (``CUBIC_SPLINE`` or ``WENDLAND_C2``), so each choice compiles its own specialised loop.
"""

from __future__ import annotations

import math

from numba import njit

CUBIC_SPLINE = 0
WENDLAND_C2 = 1
KERNEL_IDS = {"cubic_spline": CUBIC_SPLINE, "wendland_c2": WENDLAND_C2}
SUPPORT_RADIUS_OVER_H = 2.0


def cubic_spline_normalisation(h: float, dim: int) -> float:
    r"""α_D of the cubic spline (Monaghan & Lattanzio 1985; paper eq. 4, corrected in NOTES.md).

    .. math:: α_1 = \frac{2}{3h},\quad α_2 = \frac{10}{7πh^2},\quad α_3 = \frac{1}{πh^3}
    """
    if dim == 1:
        return 2.0 / (3.0 * h)
    if dim == 2:
        return 10.0 / (7.0 * math.pi * h * h)
    if dim == 3:
        return 1.0 / (math.pi * h**3)
    raise ValueError(f"dimension must be 1, 2 or 3, got {dim}")


def wendland_c2_normalisation(h: float, dim: int) -> float:
    r"""α_D of the Wendland C2 kernel with support 2h (Wendland 1995; Dehnen & Aly 2012).

    .. math:: α_2 = \frac{7}{4πh^2},\quad α_3 = \frac{21}{16πh^3}

    Only the 2D/3D form is implemented; sphfsi has no 1D scheme.
    """
    if dim == 2:
        return 7.0 / (4.0 * math.pi * h * h)
    if dim == 3:
        return 21.0 / (16.0 * math.pi * h**3)
    raise ValueError(f"the Wendland C2 kernel is defined here for dimension 2 or 3, got {dim}")


def kernel_normalisation(kernel_id: int, h: float, dim: int) -> float:
    """α_D for the kernel ``kernel_id`` at smoothing length ``h`` in ``dim`` dimensions."""
    if kernel_id == CUBIC_SPLINE:
        return cubic_spline_normalisation(h, dim)
    if kernel_id == WENDLAND_C2:
        return wendland_c2_normalisation(h, dim)
    raise ValueError(f"unknown kernel id {kernel_id}")


@njit(cache=True, inline="always")
def cubic_spline_w(q: float, alpha_d: float) -> float:
    r"""Cubic spline :math:`W = α_D f(q)`.

    .. math::
        f(q) = 1 - \tfrac32 q^2 + \tfrac34 q^3 \; (0 ≤ q < 1),\quad
        \tfrac14 (2-q)^3 \; (1 ≤ q < 2),\quad 0 \; (q ≥ 2)
    """
    if q < 1.0:
        return alpha_d * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
    if q < 2.0:
        t = 2.0 - q
        return alpha_d * 0.25 * t * t * t
    return 0.0


@njit(cache=True, inline="always")
def cubic_spline_dw_dr(q: float, h: float, alpha_d: float) -> float:
    r"""Radial derivative :math:`∂W/∂r = (α_D/h) f'(q)` of the cubic spline.

    .. math:: f'(q) = -3q + \tfrac94 q^2 \; (q < 1),\quad -\tfrac34 (2-q)^2 \; (1 ≤ q < 2)
    """
    if q < 1.0:
        return alpha_d / h * (-3.0 * q + 2.25 * q * q)
    if q < 2.0:
        t = 2.0 - q
        return -alpha_d / h * 0.75 * t * t
    return 0.0


@njit(cache=True, inline="always")
def wendland_c2_w(q: float, alpha_d: float) -> float:
    r"""Wendland C2 (2D/3D form) :math:`W = α_D (1 - q/2)^4 (2q + 1)` for q < 2."""
    if q < 2.0:
        t = 1.0 - 0.5 * q
        return alpha_d * t * t * t * t * (2.0 * q + 1.0)
    return 0.0


@njit(cache=True, inline="always")
def wendland_c2_dw_dr(q: float, h: float, alpha_d: float) -> float:
    r"""Radial derivative of Wendland C2: :math:`∂W/∂r = -5 (α_D/h) q (1 - q/2)^3`."""
    if q < 2.0:
        t = 1.0 - 0.5 * q
        return -5.0 * alpha_d / h * q * t * t * t
    return 0.0


@njit(cache=True, inline="always")
def kernel_w(kernel_id: int, q: float, alpha_d: float) -> float:
    """W for the kernel chosen by the (literal) ``kernel_id``."""
    if kernel_id == CUBIC_SPLINE:
        return cubic_spline_w(q, alpha_d)
    return wendland_c2_w(q, alpha_d)


@njit(cache=True, inline="always")
def kernel_dw_dr(kernel_id: int, q: float, h: float, alpha_d: float) -> float:
    """∂W/∂r for the kernel chosen by the (literal) ``kernel_id``."""
    if kernel_id == CUBIC_SPLINE:
        return cubic_spline_dw_dr(q, h, alpha_d)
    return wendland_c2_dw_dr(q, h, alpha_d)
