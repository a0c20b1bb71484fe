"""Analytic surface loads on the pier, evaluated at facet quadrature points (pure numpy).

Each function takes the quadrature points ``points`` (n, 3) and outward unit ``normals``
(n, 3) of a facet set (see :class:`structure.domain.FacetSet`) and returns the traction
(n, 3) in Pa that the surroundings apply to the structure. The solver turns any such array into
consistent nodal forces, so these loads travel the same path as the fluid's tractions will.

The axial coordinate s = (x - base_centre) . axis is the height above the base.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

TIME_FUNCTIONS = ("step", "ramp", "sine")


def unit(vector) -> np.ndarray:
    """``vector`` scaled to unit length (raises on a zero vector)."""
    v = np.asarray(vector, dtype=float)
    norm = np.linalg.norm(v)
    if norm == 0.0:
        raise ValueError("direction vector must not be zero")
    return v / norm


def height(points: np.ndarray, base_centre, axis) -> np.ndarray:
    """Axial coordinate s = (x - c) . e of each point, m."""
    return (np.asarray(points) - np.asarray(base_centre)) @ unit(axis)


def line_load_traction(points: np.ndarray, line_load: Callable[[np.ndarray], np.ndarray],
                       direction, perimeter: float, base_centre, axis) -> np.ndarray:
    r"""Traction that spreads a line load q(s) (N/m) evenly around the perimeter P.

    .. math:: \mathbf t = \frac{q(s)}{P}\, \mathbf d

    Integrated over a prismatic lateral surface this gives exactly q(s) per unit height, with
    P the perimeter of the *mesh* (its lateral area over its height), so that the total force
    is the analytic one.
    """
    s = height(points, base_centre, axis)
    return np.outer(np.asarray(line_load(s), dtype=float) / perimeter, unit(direction))


def half_surface_pressure(points: np.ndarray, normals: np.ndarray, pressure: float | np.ndarray,
                          direction) -> np.ndarray:
    r"""Pressure p on the half of the surface that faces the oncoming load, zero elsewhere.

    .. math:: \mathbf t = -p\, \mathbf n \quad \text{where } \mathbf n \cdot \mathbf d < 0

    On a circular cylinder of diameter D the resultant is p D per unit height along d
    (the pressure times the projected area).
    """
    d = unit(direction)
    facing = (normals @ d) < 0.0
    p = np.broadcast_to(np.asarray(pressure, dtype=float), (len(points),))
    return -(p * facing)[:, None] * normals


def hydrostatic_pressure(points: np.ndarray, normals: np.ndarray, direction, water_density: float,
                         gravity: float, level: float, base_centre, axis) -> np.ndarray:
    r"""One-sided hydrostatic pressure p = rho_w g (h - s) below the level h, on the facing half.

    .. math:: \mathbf t = -\rho_w g \max(h - s, 0)\, \mathbf n
              \quad \text{where } \mathbf n \cdot \mathbf d < 0

    On a cylinder of diameter D the resultant is rho_w g h^2 D / 2 along d, acting at h/3.
    """
    s = height(points, base_centre, axis)
    pressure = water_density * gravity * np.maximum(level - s, 0.0)
    return half_surface_pressure(points, normals, pressure, direction)


def wave_number(period: float, depth: float, gravity: float = 9.81) -> float:
    """Linear-wave number k from omega^2 = g k tanh(k d) (Newton iteration), 1/m."""
    omega = 2.0 * math.pi / period
    k = omega**2 / gravity / math.sqrt(math.tanh(omega**2 * depth / gravity))  # Fenton-McKee
    for _ in range(50):
        f = gravity * k * math.tanh(k * depth) - omega**2
        df = gravity * math.tanh(k * depth) + gravity * k * depth / math.cosh(k * depth) ** 2
        step = f / df
        k -= step
        if abs(step) < 1e-14 * k:
            break
    return k


def morison_line_load(s: np.ndarray, *, diameter: float, depth: float, water_density: float,
                      drag_coefficient: float, inertia_coefficient: float,
                      current_velocity: float = 0.0, wave_height: float = 0.0,
                      wave_period: float = 1.0, phase: float = 0.0,
                      gravity: float = 9.81) -> np.ndarray:
    r"""Morison in-line force per unit height (N/m) at height s above the bed, zero above d.

    .. math::
        f(s) = \rho C_m \frac{\pi D^2}{4} \dot u + \tfrac12 \rho C_d D\, u |u|,
        \quad
        u = U_c + \frac{\pi H}{T} \frac{\cosh k s}{\sinh k d} \cos\theta,
        \quad
        \dot u = \frac{2\pi^2 H}{T^2} \frac{\cosh k s}{\sinh k d} \sin\theta

    with linear (Airy) kinematics at phase theta = omega t (wave crest at theta = 0) and
    ``../shared/references/README.md`` section 3 (Morison). Evaluated to the still-water level
    only (no stretching).
    """
    s = np.asarray(s, dtype=float)
    u = np.full_like(s, current_velocity)
    dudt = np.zeros_like(s)
    if wave_height > 0.0:
        k = wave_number(wave_period, depth, gravity)
        shape = np.cosh(k * np.clip(s, 0.0, depth)) / math.sinh(k * depth)
        u = u + math.pi * wave_height / wave_period * shape * math.cos(phase)
        dudt = 2.0 * math.pi**2 * wave_height / wave_period**2 * shape * math.sin(phase)
    force = (water_density * inertia_coefficient * math.pi * diameter**2 / 4.0 * dudt
             + 0.5 * water_density * drag_coefficient * diameter * u * np.abs(u))
    return np.where((s >= 0.0) & (s <= depth), force, 0.0)


def time_factor(kind: str, t: float, ramp_time: float = 0.0, frequency: float = 0.0) -> float:
    """Amplitude factor of a load history at time t (s).

    ``step``: 1 for t >= 0 (suddenly applied); ``ramp``: min(t / T_r, 1);
    ``sine``: sin(2 pi f t).
    """
    if kind == "step":
        return 1.0
    if kind == "ramp":
        return 1.0 if ramp_time <= 0.0 else min(max(t / ramp_time, 0.0), 1.0)
    if kind == "sine":
        return math.sin(2.0 * math.pi * frequency * t)
    raise ValueError(f"unknown time function {kind!r}; known: {', '.join(TIME_FUNCTIONS)}")
