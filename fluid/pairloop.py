"""The pair loops: the rates of change of every particle, and the Adami wall extrapolation.

Each loop is a gather over the cell list (see :mod:`fluid.neighbours`): particle a sums over its
neighbours b in a fixed order, so the result does not depend on the thread count.

The loops here are templates: plain functions that read the physics switches (``KERNEL_ID``,
``VISCOSITY_ID``, ``DIFFUSION_ID``, ``XSPH_ON``, ``DBC_WALLS``), the dimension ``DIM`` and the
cell-search reach ``CELL_REACH`` as module constants. The
``*_kernel`` getters compile one specialisation per combination with :mod:`fluid.specialise`,
in which the switched-off terms do not exist.

Particle kinds: 0 fluid, 1 wall, 2 body (a body is a wall that moves).
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from fluid.equations import (
    artificial_viscosity,
    density_diffusion,
    hydrostatic_density_difference,
    laminar_viscosity_factor,
    tait_density,
)
from fluid.kernels import kernel_dw_dr, kernel_w
from fluid.neighbours import cell_coordinates, cell_reach
from fluid.specialise import specialise

FLUID = 0
WALL = 1
BODY = 2

VISCOSITY_ARTIFICIAL = 0
VISCOSITY_LAMINAR = 1
VISCOSITY_IDS = {"artificial": VISCOSITY_ARTIFICIAL, "laminar": VISCOSITY_LAMINAR}

DIFFUSION_NONE = 0
DIFFUSION_MOLTENI = 1
DIFFUSION_FOURTAKAS = 2
DIFFUSION_IDS = {
    "none": DIFFUSION_NONE,
    "molteni": DIFFUSION_MOLTENI,
    "fourtakas": DIFFUSION_FOURTAKAS,
}

WALLS_DBC = 0
WALLS_ADAMI = 1
WALL_IDS = {"dbc": WALLS_DBC, "adami": WALLS_ADAMI}

# Template switches. These values only let the templates run as plain Python (in tests or a
# debugger); each specialised copy made by fluid.specialise sets its own.
DIM = 2
CELL_REACH = 1
KERNEL_ID = 0
VISCOSITY_ID = VISCOSITY_ARTIFICIAL
DIFFUSION_ID = DIFFUSION_NONE
XSPH_ON = 0
DBC_WALLS = 0


def fluid_rates(
    active, position, velocity, velocity_viscous, density, pressure, sound, mass, kind,
    cell_index, order, cell_start, nx, ny, nz,
    h, alpha_d, rho0, b_coeff, gamma, c0, alpha, nu, delta, gravity,
    acceleration, density_rate, xsph_velocity, max_mu, neighbour_count,
):
    r"""Momentum, continuity and XSPH rates of every particle (paper eqs. 5, 7, 13).

    .. math::
        \frac{dρ_a}{dt} = \sum_b m_b\, v_{ab}·∇_a W_{ab} + D_a,\qquad
        \frac{dv_a}{dt} = -\sum_b m_b\left(\frac{P_a}{ρ_a^2} + \frac{P_b}{ρ_b^2} + Π_{ab}\right)
        ∇_a W_{ab} + g,\qquad
        \hat v_a = \sum_b \frac{m_b}{\bar ρ_{ab}} v_{ba} W_{ab}

    ``velocity_viscous`` is the velocity that b presents in the viscous term: the fluid's own,
    or for walls the no-slip velocity extrapolated by :func:`adami_wall_state`.
    Boundary particles get a density rate only with DBC walls (Crespo et al. 2007), from their
    fluid neighbours. ``max_mu`` holds max_b |h v_ab·x_ab/(r²+η²)| for the time step, and
    ``neighbour_count`` the number of neighbours inside the support.

    Only the particles listed in ``active`` (the fluid, plus the boundary with DBC walls) are
    computed; the loop runs over that list so that the threads share the work evenly.
    """
    dim = DIM
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    eta2 = 0.01 * h * h
    for slot_a in prange(active.shape[0]):
        a = active[slot_a]
        kind_a = kind[a]
        rho_a = density[a]
        p_a = pressure[a]
        c_a = sound[a]
        p_over_rho2_a = p_a / (rho_a * rho_a)
        drho = 0.0
        mu_max = 0.0
        count = 0
        acc0 = 0.0
        acc1 = 0.0
        acc2 = 0.0
        xs0 = 0.0
        xs1 = 0.0
        xs2 = 0.0
        xa0 = position[a, 0]
        xa1 = position[a, 1]
        xa2 = position[a, 2] if dim == 3 else 0.0
        va0 = velocity[a, 0]
        va1 = velocity[a, 1]
        va2 = velocity[a, 2] if dim == 3 else 0.0
        cx, cy, cz = cell_coordinates(cell_index[a], nx, ny)
        x_lo = max(cx - CELL_REACH, 0)
        x_hi = min(cx + CELL_REACH, nx - 1)
        for zz in range(max(cz - CELL_REACH, 0), min(cz + CELL_REACH, nz - 1) + 1):
            for yy in range(max(cy - CELL_REACH, 0), min(cy + CELL_REACH, ny - 1) + 1):
                row = nx * (yy + ny * zz)
                for slot in range(cell_start[row + x_lo], cell_start[row + x_hi + 1]):
                    b = order[slot]
                    dx0 = xa0 - position[b, 0]
                    dx1 = xa1 - position[b, 1]
                    dx2 = xa2 - position[b, 2] if dim == 3 else 0.0
                    r2 = dx0 * dx0 + dx1 * dx1 + dx2 * dx2
                    if r2 >= support2 or b == a:
                        continue
                    kind_b = kind[b]
                    if kind_a != FLUID and kind_b != FLUID:
                        continue
                    count += 1
                    r = math.sqrt(r2)
                    inv_r2_eta2 = 1.0 / (r2 + eta2)
                    f = kernel_dw_dr(KERNEL_ID, r * inv_h, h, alpha_d) / r
                    g0 = f * dx0
                    g1 = f * dx1
                    g2 = f * dx2
                    m_b = mass[b]
                    rho_b = density[b]
                    # Continuity with the prescribed velocity of b (zero flux through walls).
                    dv0 = va0 - velocity[b, 0]
                    dv1 = va1 - velocity[b, 1]
                    dv2 = va2 - velocity[b, 2] if dim == 3 else 0.0
                    drho += m_b * (dv0 * g0 + dv1 * g1 + dv2 * g2)
                    if kind_a != FLUID:
                        continue
                    if kind_b != FLUID:
                        dv0 = va0 - velocity_viscous[b, 0]
                        dv1 = va1 - velocity_viscous[b, 1]
                        dv2 = va2 - velocity_viscous[b, 2] if dim == 3 else 0.0
                    vdotx = dv0 * dx0 + dv1 * dx1 + dv2 * dx2
                    mu = h * vdotx * inv_r2_eta2
                    if abs(mu) > mu_max:
                        mu_max = abs(mu)
                    coeff = p_over_rho2_a + pressure[b] / (rho_b * rho_b)
                    if VISCOSITY_ID == VISCOSITY_ARTIFICIAL:
                        coeff += artificial_viscosity(
                            vdotx, mu, 0.5 * (c_a + sound[b]), 0.5 * (rho_a + rho_b), alpha
                        )
                    acc0 -= m_b * coeff * g0
                    acc1 -= m_b * coeff * g1
                    acc2 -= m_b * coeff * g2
                    if VISCOSITY_ID == VISCOSITY_LAMINAR:
                        xdotdw = dx0 * g0 + dx1 * g1 + dx2 * g2
                        lam = laminar_viscosity_factor(xdotdw, r2, h, rho_a, rho_b, m_b, nu)
                        acc0 += lam * dv0
                        acc1 += lam * dv1
                        acc2 += lam * dv2
                    if kind_b == FLUID:
                        if DIFFUSION_ID != 0:
                            xdotdw = dx0 * g0 + dx1 * g1 + dx2 * g2
                            drho_ba = rho_b - rho_a
                            if DIFFUSION_ID == DIFFUSION_FOURTAKAS:
                                gdotx = gravity[0] * dx0 + gravity[1] * dx1
                                if dim == 3:
                                    gdotx += gravity[2] * dx2
                                # Fourtakas' ρ^H_ba, taken about a's own pressure: exact for
                                # a fluid at rest at any depth (see equations.py).
                                drho_ba -= hydrostatic_density_difference(
                                    gdotx, rho_a, b_coeff + p_a, gamma
                                )
                            drho += density_diffusion(
                                drho_ba, xdotdw, inv_r2_eta2, h, c0, delta, m_b / rho_b
                            )
                        if XSPH_ON:
                            wab = kernel_w(KERNEL_ID, r * inv_h, alpha_d)
                            s = m_b / (0.5 * (rho_a + rho_b)) * wab
                            xs0 -= s * dv0
                            xs1 -= s * dv1
                            xs2 -= s * dv2
        density_rate[a] = drho
        max_mu[a] = mu_max
        neighbour_count[a] = count
        if kind_a == FLUID:
            acceleration[a, 0] = acc0 + gravity[0]
            acceleration[a, 1] = acc1 + gravity[1]
            if dim == 3:
                acceleration[a, 2] = acc2 + gravity[2]
            if XSPH_ON:
                xsph_velocity[a, 0] = xs0
                xsph_velocity[a, 1] = xs1
                if dim == 3:
                    xsph_velocity[a, 2] = xs2


def adami_wall_state(
    boundary, position, velocity, density, pressure, kind, wall_acceleration,
    cell_index, order, cell_start, nx, ny, nz,
    h, alpha_d, rho0, b_coeff, gamma, gravity, no_slip, velocity_viscous,
):
    r"""Generalised wall boundary of Adami, Hu & Adams (2012), eqs. 22–23 and 27.

    For each wall or body particle w, from its fluid neighbours f:

    .. math::
        P_w = \frac{\sum_f P_f W_{wf} + (g - a_w)·\sum_f ρ_f x_{wf} W_{wf}}{\sum_f W_{wf}},
        \qquad ρ_w = ρ_0 (1 + P_w/B)^{1/γ},\qquad
        \tilde v_w = \frac{\sum_f v_f W_{wf}}{\sum_f W_{wf}}

    The viscous term then sees the wall move at 2 v_w − ṽ_w (no-slip) or v_w (free-slip).
    Writes ``pressure``, ``density`` and ``velocity_viscous`` of the particles listed in
    ``boundary`` (the fluid's entries of ``velocity_viscous`` are never read).
    """
    dim = DIM
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    for slot_w in prange(boundary.shape[0]):
        w = boundary[slot_w]
        sum_w = 0.0
        sum_p = 0.0
        sum_rx0 = 0.0
        sum_rx1 = 0.0
        sum_rx2 = 0.0
        sv0 = 0.0
        sv1 = 0.0
        sv2 = 0.0
        cx, cy, cz = cell_coordinates(cell_index[w], nx, ny)
        x_lo = max(cx - CELL_REACH, 0)
        x_hi = min(cx + CELL_REACH, nx - 1)
        for zz in range(max(cz - CELL_REACH, 0), min(cz + CELL_REACH, nz - 1) + 1):
            for yy in range(max(cy - CELL_REACH, 0), min(cy + CELL_REACH, ny - 1) + 1):
                row = nx * (yy + ny * zz)
                for slot in range(cell_start[row + x_lo], cell_start[row + x_hi + 1]):
                    f = order[slot]
                    if kind[f] != FLUID:
                        continue
                    dx0 = position[w, 0] - position[f, 0]
                    dx1 = position[w, 1] - position[f, 1]
                    dx2 = position[w, 2] - position[f, 2] if dim == 3 else 0.0
                    r2 = dx0 * dx0 + dx1 * dx1 + dx2 * dx2
                    if r2 >= support2:
                        continue
                    wwf = kernel_w(KERNEL_ID, math.sqrt(r2) * inv_h, alpha_d)
                    sum_w += wwf
                    sum_p += pressure[f] * wwf
                    rw = density[f] * wwf
                    sum_rx0 += rw * dx0
                    sum_rx1 += rw * dx1
                    sum_rx2 += rw * dx2
                    sv0 += velocity[f, 0] * wwf
                    sv1 += velocity[f, 1] * wwf
                    if dim == 3:
                        sv2 += velocity[f, 2] * wwf
        if sum_w > 0.0:
            ga0 = gravity[0] - wall_acceleration[w, 0]
            ga1 = gravity[1] - wall_acceleration[w, 1]
            body = ga0 * sum_rx0 + ga1 * sum_rx1
            if dim == 3:
                body += (gravity[2] - wall_acceleration[w, 2]) * sum_rx2
            p_w = (sum_p + body) / sum_w
            pressure[w] = p_w
            density[w] = tait_density(p_w, rho0, b_coeff, gamma)
            if no_slip:
                velocity_viscous[w, 0] = 2.0 * velocity[w, 0] - sv0 / sum_w
                velocity_viscous[w, 1] = 2.0 * velocity[w, 1] - sv1 / sum_w
                if dim == 3:
                    velocity_viscous[w, 2] = 2.0 * velocity[w, 2] - sv2 / sum_w
            else:
                for k in range(dim):
                    velocity_viscous[w, k] = velocity[w, k]
        else:
            pressure[w] = 0.0
            density[w] = rho0
            for k in range(dim):
                velocity_viscous[w, k] = velocity[w, k]


def shepard_probe(
    probes, position, pressure, mass, density, kind, h, alpha_d
):
    r"""Shepard-normalised SPH interpolation of pressure at probe points, fluid only.

    .. math:: P(x) = \frac{\sum_f P_f W(x - x_f) V_f}{\sum_f W(x - x_f) V_f}

    A brute-force loop over particles per probe: probes are few and are sampled only at
    output times.
    """
    nprobe = probes.shape[0]
    dim = probes.shape[1]
    out = np.full(nprobe, np.nan)
    support2 = 4.0 * h * h
    for p in prange(nprobe):
        num = 0.0
        den = 0.0
        for f in range(position.shape[0]):
            if kind[f] != FLUID:
                continue
            r2 = 0.0
            for k in range(dim):
                d = probes[p, k] - position[f, k]
                r2 += d * d
            if r2 >= support2:
                continue
            wv = kernel_w(KERNEL_ID, math.sqrt(r2) / h, alpha_d) * mass[f] / density[f]
            num += pressure[f] * wv
            den += wv
        if den > 0.0:
            out[p] = num / den
    return out


_HELPERS = ("fluid.kernels", "fluid.equations", "fluid.neighbours")


def fluid_rates_kernel(dim: int, kernel_id: int, viscosity_id: int, diffusion_id: int,
                       xsph_on: bool, dbc_walls: bool):
    """The :func:`fluid_rates` loop specialised for one dimension and choice of physics."""
    return specialise(
        fluid_rates,
        {"DIM": dim, "CELL_REACH": cell_reach(dim), "KERNEL_ID": kernel_id,
         "VISCOSITY_ID": viscosity_id,
         "DIFFUSION_ID": diffusion_id, "XSPH_ON": int(xsph_on), "DBC_WALLS": int(dbc_walls)},
        helper_modules=_HELPERS,
    )


def adami_wall_kernel(dim: int, kernel_id: int):
    """The :func:`adami_wall_state` loop specialised for one dimension and kernel."""
    return specialise(adami_wall_state, {"DIM": dim, "CELL_REACH": cell_reach(dim),
                                         "KERNEL_ID": kernel_id}, helper_modules=_HELPERS)


def shepard_probe_kernel(kernel_id: int):
    """The :func:`shepard_probe` loop specialised for one kernel."""
    return specialise(shepard_probe, {"KERNEL_ID": kernel_id}, helper_modules=_HELPERS)
