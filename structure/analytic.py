"""Closed-form and semi-analytic beam references for the cantilever pier (pure numpy).

The pier is a cantilever of length L clamped at z = 0, of bending stiffness EI, shear
stiffness kappa*G*A and mass per unit length m. All functions use SI units.

References
----------
- Timoshenko, S. P. & Gere, J. M. (1972). *Mechanics of Materials*: cantilever deflections,
  unit-load (reciprocity) method.
- Cowper, G. R. (1966). The shear coefficient in Timoshenko's beam theory. *J. Appl. Mech.*
  33(2), 335-340: kappa for solid and hollow circles.
- Blevins, R. D. (1979). *Formulas for Natural Frequency and Mode Shape*: beta_n L of a
  clamped-free beam.
- ``../shared/references/README.md`` section 4 (the project's reference numbers).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: beta_n L of a clamped-free Euler-Bernoulli beam (roots of 1 + cos(bL) cosh(bL) = 0).
CANTILEVER_BETA_L = (1.8751040687, 4.6940911330, 7.8547574382)


@dataclass(frozen=True)
class CircularSection:
    """Cross-section of a solid (``inner_diameter = 0``) or hollow circular member.

    Attributes
    ----------
    area : float
        A = pi (D^2 - d^2) / 4, m^2.
    second_moment : float
        I = pi (D^4 - d^4) / 64, m^4.
    inner_ratio : float
        m = d / D, the ratio used by Cowper's hollow-circle kappa.
    """

    diameter: float
    inner_diameter: float = 0.0

    @classmethod
    def from_wall(cls, diameter: float, wall_thickness: float) -> CircularSection:
        """A section of outer diameter D and wall thickness t (t = 0: solid)."""
        inner = 0.0 if wall_thickness <= 0.0 else diameter - 2.0 * wall_thickness
        return cls(diameter, inner)

    @property
    def area(self) -> float:
        return math.pi * (self.diameter**2 - self.inner_diameter**2) / 4.0

    @property
    def second_moment(self) -> float:
        return math.pi * (self.diameter**4 - self.inner_diameter**4) / 64.0

    @property
    def inner_ratio(self) -> float:
        return self.inner_diameter / self.diameter

    def shear_coefficient(self, poisson_ratio: float) -> float:
        r"""Cowper's (1966) kappa for a hollow circle; the solid circle is m = 0.

        .. math::
            \kappa = \frac{6(1+\nu)(1+m^2)^2}{(7+6\nu)(1+m^2)^2 + (20+12\nu)m^2},
            \qquad \kappa_{solid} = \frac{6(1+\nu)}{7+6\nu}
        """
        nu, m2 = poisson_ratio, self.inner_ratio**2
        return 6.0 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)


@dataclass(frozen=True)
class Cantilever:
    """A prismatic cantilever: E (Pa), nu, L (m) and its section; G = E / (2(1 + nu))."""

    youngs_modulus: float
    poisson_ratio: float
    length: float
    section: CircularSection

    @property
    def bending_stiffness(self) -> float:
        """EI, N m^2."""
        return self.youngs_modulus * self.section.second_moment

    @property
    def shear_stiffness(self) -> float:
        """kappa G A, N, with Cowper's kappa."""
        shear_modulus = self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
        return self.section.shear_coefficient(self.poisson_ratio) * shear_modulus * \
            self.section.area

    # --- static -------------------------------------------------------------------------
    def tip_deflection_uniform(self, line_load: float) -> tuple[float, float]:
        r"""Tip deflection under a uniform line load q (N/m): (bending, shear) parts, m.

        .. math:: \delta = \frac{qL^4}{8EI} + \frac{qL^2}{2\kappa G A}
        """
        q, L = line_load, self.length
        return q * L**4 / (8.0 * self.bending_stiffness), q * L**2 / (2.0 * self.shear_stiffness)

    def tip_deflection_point(self, force: float) -> tuple[float, float]:
        r"""Tip deflection under a tip force P (N): (bending, shear) parts, m.

        .. math:: \delta = \frac{PL^3}{3EI} + \frac{PL}{\kappa G A}
        """
        P, L = force, self.length
        return P * L**3 / (3.0 * self.bending_stiffness), P * L / self.shear_stiffness

    def influence(self, z: np.ndarray, s: np.ndarray) -> np.ndarray:
        r"""Deflection at z due to a unit lateral force at s (Timoshenko cantilever), m/N.

        .. math::
            g(z, s) = \frac{a^2 (3b - a)}{6EI} + \frac{a}{\kappa G A},
            \quad a = \min(z, s),\ b = \max(z, s)
        """
        a, b = np.minimum(z, s), np.maximum(z, s)
        return a**2 * (3.0 * b - a) / (6.0 * self.bending_stiffness) + a / self.shear_stiffness

    def deflection(
        self,
        z: np.ndarray,
        line_load: Callable[[np.ndarray], np.ndarray] | None = None,
        tip_force: float = 0.0,
        breakpoints: tuple[float, ...] = (),
        quadrature_points: int = 64,
    ) -> np.ndarray:
        """Lateral deflection w(z) under a line-load profile q(s) (N/m) and a tip force (N).

        Superposition of the influence function: w(z) = int_0^L g(z, s) q(s) ds + P g(z, L),
        integrated by Gauss-Legendre on each interval between ``breakpoints`` (place them at
        kinks of q, such as the still-water level). For q = const this reproduces
        :meth:`tip_deflection_uniform` at z = L.
        """
        z = np.atleast_1d(np.asarray(z, dtype=float))
        w = tip_force * self.influence(z, np.full_like(z, self.length))
        if line_load is not None:
            x, wq = np.polynomial.legendre.leggauss(quadrature_points)
            edges = sorted({0.0, self.length, *[b for b in breakpoints if 0 < b < self.length]})
            for lo, hi in zip(edges[:-1], edges[1:], strict=True):
                s = 0.5 * (hi - lo) * x + 0.5 * (hi + lo)
                weights = 0.5 * (hi - lo) * wq * np.asarray(line_load(s), dtype=float)
                w = w + self.influence(z[:, None], s[None, :]) @ weights
        return w

    # --- modal --------------------------------------------------------------------------
    def frequency(self, mass_per_length: float, mode: int = 1) -> float:
        r"""Euler-Bernoulli clamped-free bending frequency, Hz.

        .. math:: f_n = \frac{(\beta_n L)^2}{2\pi} \sqrt{\frac{EI}{m L^4}}
        """
        beta_l = CANTILEVER_BETA_L[mode - 1]
        return beta_l**2 / (2 * math.pi) * math.sqrt(
            self.bending_stiffness / (mass_per_length * self.length**4))

    def frequency_two_mass(self, mass_lower: float, mass_upper: float, split: float,
                           mode: int = 1) -> float:
        """Exact Euler-Bernoulli frequency (Hz) with mass m1 on [0, a) and m2 on [a, L].

        This is the wet pier with added mass on the wetted length a: m1 = m_s + m_a and
        m2 = m_s. Each segment solves EI w'''' = m_i omega^2 w, so
        w_i = A cos(b_i x) + B sin(b_i x) + C cosh(b_i x) + D sinh(b_i x) with
        b_i^4 = m_i omega^2 / EI. Clamped at 0 (w = w' = 0), free at L (w'' = w''' = 0) and
        w, w', w'', w''' continuous at a give an 8x8 determinant whose n-th root in omega
        is found by a sign scan and bisection.
        """
        L = self.length
        if not 0.0 < split < L or mass_lower == mass_upper:
            mass = mass_lower if split >= L else mass_upper
            return self.frequency(mass if split > 0 else mass_upper, mode)
        ei = self.bending_stiffness

        def rows(beta: float, x: float) -> np.ndarray:
            c, s = math.cos(beta * x), math.sin(beta * x)
            ch, sh = math.cosh(beta * x), math.sinh(beta * x)
            return np.array([
                [c, s, ch, sh],
                [-beta * s, beta * c, beta * sh, beta * ch],
                [-beta**2 * c, -beta**2 * s, beta**2 * ch, beta**2 * sh],
                [beta**3 * s, -beta**3 * c, beta**3 * sh, beta**3 * ch],
            ])

        def determinant(omega: float) -> float:
            b1 = (mass_lower * omega**2 / ei) ** 0.25
            b2 = (mass_upper * omega**2 / ei) ** 0.25
            matrix = np.zeros((8, 8))
            matrix[0:2, 0:4] = rows(b1, 0.0)[0:2]          # clamped base
            matrix[2:6, 0:4] = rows(b1, split)             # continuity at the waterline,
            matrix[2:6, 4:8] = -rows(b2, 0.0)              # segment 2 in local x = z - a
            matrix[6:8, 4:8] = rows(b2, L - split)[2:4]    # free tip
            # Scale the columns so the sign test is not swamped by cosh growth.
            return float(np.linalg.det(matrix / np.abs(matrix).max(axis=0)))

        heavy = max(mass_lower, mass_upper)
        light = min(mass_lower, mass_upper)
        low = 0.5 * 2 * math.pi * self.frequency(heavy, mode)
        high = 1.5 * 2 * math.pi * self.frequency(light, mode)
        grid = np.linspace(0.05 * low, high, 400 * mode)
        values = [determinant(w) for w in grid]
        roots = [i for i in range(len(grid) - 1) if values[i] * values[i + 1] < 0]
        if len(roots) < mode:
            raise RuntimeError("no sign change found for the two-mass cantilever frequency")
        a, b = grid[roots[mode - 1]], grid[roots[mode - 1] + 1]
        fa = values[roots[mode - 1]]
        for _ in range(80):
            mid = 0.5 * (a + b)
            fm = determinant(mid)
            if fa * fm <= 0:
                b = mid
            else:
                a, fa = mid, fm
        return 0.5 * (a + b) / (2 * math.pi)


def added_mass_per_length(water_density: float, added_mass_coefficient: float,
                          diameter: float) -> float:
    r"""Potential-flow added mass per unit length of a circular cylinder, kg/m.

    .. math:: m_a = \rho_w C_a \pi D^2 / 4
    """
    return water_density * added_mass_coefficient * math.pi * diameter**2 / 4.0


def cantilever_mode_shape(mode: int, x: np.ndarray) -> np.ndarray:
    r"""Clamped-free Euler-Bernoulli mode shape at x/L in [0, 1] (unit tip amplitude 2).

    .. math::
        \phi_n = \cosh \beta x - \cos \beta x - \sigma_n (\sinh \beta x - \sin \beta x),
        \quad \sigma_n = \frac{\cosh \beta L + \cos \beta L}{\sinh \beta L + \sin \beta L}
    """
    beta = CANTILEVER_BETA_L[mode - 1] if mode <= len(CANTILEVER_BETA_L) else \
        (2 * mode - 1) * math.pi / 2
    sigma = (math.cosh(beta) + math.cos(beta)) / (math.sinh(beta) + math.sin(beta))
    bx = beta * np.asarray(x, dtype=float)
    return np.cosh(bx) - np.cos(bx) - sigma * (np.sinh(bx) - np.sin(bx))


def step_response_peak_ratio(load: str, num_modes: int = 6, samples: int = 20000) -> float:
    """Peak tip deflection over the static one for a suddenly applied constant load.

    Undamped modal superposition of the Euler-Bernoulli cantilever,
    u(L, t) = sum_n c_n (1 - cos omega_n t), with c_n the modal parts of the static tip
    deflection (sum_n c_n = u_static). A single mode gives exactly 2; the higher modes shift
    it slightly (``load = "uniform"``: 2.025, ``"tip"``: close to 2).
    """
    x = np.linspace(0.0, 1.0, 4001)
    betas = [CANTILEVER_BETA_L[n] if n < 3 else (2 * n + 1) * math.pi / 2
             for n in range(num_modes)]
    parts, omegas = [], []
    for n in range(num_modes):
        phi = cantilever_mode_shape(n + 1, x)
        modal_mass = np.trapz(phi**2, x)
        force = np.trapz(phi, x) if load == "uniform" else phi[-1]
        omega2 = betas[n] ** 4
        parts.append(phi[-1] * force / (modal_mass * omega2))
        omegas.append(math.sqrt(omega2))
    parts, omegas = np.array(parts), np.array(omegas)
    t = np.linspace(0.0, 2.0 * 2.0 * math.pi / omegas[0], samples)
    response = (parts[None, :] * (1.0 - np.cos(omegas[None, :] * t[:, None]))).sum(axis=1)
    return float(response.max() / parts.sum())


def plane_strain_strip_tip_deflection(youngs_modulus: float, poisson_ratio: float,
                                      length: float, thickness: float,
                                      line_load: float) -> tuple[float, float]:
    r"""Tip deflection of a clamped strip in plane strain (per unit depth) under a uniform
    lateral load q (N/m per metre of depth): (bending, shear) parts, m.

    A 2D plane-strain bar is a wide plate strip: its bending stiffness per unit depth is
    D = E t^3 / (12 (1 - nu^2)) (Timoshenko & Woinowsky-Krieger 1959, cylindrical bending),
    its shear stiffness kappa G t with G = E / (2 (1 + nu)) and kappa = 5/6 (rectangle):

    .. math::
        \delta = \frac{q L^4}{8 D} + \frac{q L^2}{2 \kappa G t}
    """
    bending = youngs_modulus * thickness**3 / (12.0 * (1.0 - poisson_ratio**2))
    shear = (5.0 / 6.0) * youngs_modulus / (2.0 * (1.0 + poisson_ratio)) * thickness
    q, L = line_load, length
    return q * L**4 / (8.0 * bending), q * L**2 / (2.0 * shear)
