r"""Implicit time-integration parameters for M a + C v + K u = F(t) (pure Python).

Both schemes share the Newmark updates

.. math::
    u_{n+1} = u_n + \Delta t\, v_n + \Delta t^2 [(\tfrac12 - \beta) a_n + \beta a_{n+1}],
    \qquad
    v_{n+1} = v_n + \Delta t [(1 - \gamma) a_n + \gamma a_{n+1}],

and enforce the equation of motion at the intermediate levels of the generalised-alpha method,

.. math::
    M a_{n+1-\alpha_m} + C v_{n+1-\alpha_f} + K u_{n+1-\alpha_f} = F(t_{n+1-\alpha_f}),
    \qquad x_{n+1-\alpha} = (1-\alpha) x_{n+1} + \alpha x_n .

Newmark's average acceleration (trapezoidal) rule is alpha_m = alpha_f = 0, gamma = 1/2,
beta = 1/4: unconditionally stable, second order, no numerical damping, period error about
(omega dt)^2 / 12.

References
----------
- Newmark, N. M. (1959). A method of computation for structural dynamics. *J. Eng. Mech. Div.*
  85(3), 67-94.
- Chung, J. & Hulbert, G. M. (1993). A time integration algorithm for structural dynamics with
  improved numerical dissipation: the generalized-alpha method. *J. Appl. Mech.* 60, 371-375.
"""

from __future__ import annotations

from dataclasses import dataclass

SCHEMES = ("newmark", "generalized_alpha")


@dataclass(frozen=True)
class SchemeParameters:
    """alpha_m, alpha_f, gamma and beta of a member of the generalised-alpha family."""

    alpha_m: float
    alpha_f: float
    gamma: float
    beta: float


def scheme_parameters(scheme: str, rho_infinity: float = 1.0) -> SchemeParameters:
    r"""Parameters of ``"newmark"`` (average acceleration) or ``"generalized_alpha"``.

    For the generalised-alpha method (Chung & Hulbert 1993) with spectral radius at infinite
    frequency rho_inf in [0, 1]:

    .. math::
        \alpha_m = \frac{2\rho_\infty - 1}{\rho_\infty + 1},\quad
        \alpha_f = \frac{\rho_\infty}{\rho_\infty + 1},\quad
        \gamma = \tfrac12 - \alpha_m + \alpha_f,\quad
        \beta = \tfrac14 (1 - \alpha_m + \alpha_f)^2 .

    rho_inf = 1 reduces it to the average-acceleration rule.
    """
    if scheme == "newmark":
        return SchemeParameters(0.0, 0.0, 0.5, 0.25)
    if scheme == "generalized_alpha":
        if not 0.0 <= rho_infinity <= 1.0:
            raise ValueError(f"rho_infinity must be in [0, 1], got {rho_infinity}")
        alpha_m = (2.0 * rho_infinity - 1.0) / (rho_infinity + 1.0)
        alpha_f = rho_infinity / (rho_infinity + 1.0)
        gamma = 0.5 - alpha_m + alpha_f
        return SchemeParameters(alpha_m, alpha_f, gamma, 0.25 * (1.0 - alpha_m + alpha_f) ** 2)
    raise ValueError(f"unknown time scheme {scheme!r}; known: {', '.join(SCHEMES)}")
