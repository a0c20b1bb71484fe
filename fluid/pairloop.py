"""The pair loops: the rates of change of every particle, the Adami wall extrapolation, the
open-boundary buffers, the SPS stress and the forces on bodies.

Each loop is a gather over the cell list (see :mod:`fluid.neighbours`): particle a sums over its
neighbours b in a fixed order, so the result does not depend on the thread count. Every loop
walks the same stencil (:func:`fluid.neighbours.count_pairs_cell_list` is its reference copy):
the cells within ``CELL_REACH`` of a's cell, wrapped along periodic axes, where the separation is
taken to its nearest image.

The loops here are templates: plain functions that read the physics switches (``KERNEL_ID``,
``VISCOSITY_ID``, ``DIFFUSION_ID``, ``XSPH_ON``, ``DBC_WALLS``, ``SHIFTING_ON``,
``TWO_SIDED``), the dimension
``DIM``, the cell-search reach ``CELL_REACH`` and the periodic axes ``PERIODIC_X/Y/Z`` as module
constants. The ``*_kernel`` getters compile one specialisation per combination with
:mod:`fluid.specialise`, in which the switched-off terms do not exist.

Particle kinds (:mod:`fluid.particles`): 0 fluid, 1 wall, 2 body, 3 inflow and 4 outflow buffer,
5 spare (never in a neighbour search).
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
    shifting_weight,
    smagorinsky_viscosity,
    sps_stress,
    tait_density,
)
from fluid.kernels import kernel_dw_dr, kernel_w
from fluid.neighbours import (
    cell_coordinates,
    cell_reach,
    minimum_image,
    row_slots,
    stencil_cell,
)
from fluid.particles import FLUID, INFLOW, OUTFLOW
from fluid.specialise import specialise

VISCOSITY_ARTIFICIAL = 0
VISCOSITY_LAMINAR = 1
#: laminar (Morris) viscosity plus the SPS turbulence model of Dalrymple & Rogers (2006)
VISCOSITY_SPS = 2
VISCOSITY_IDS = {"artificial": VISCOSITY_ARTIFICIAL, "laminar": VISCOSITY_LAMINAR,
                 "sps": VISCOSITY_SPS}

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

#: how Adami walls extend the fluid velocity for the no-slip viscous term
#: (:func:`adami_wall_state`)
NO_SLIP_VELOCITIES = ("adami", "linear")

#: two-sided bodies: fluid within SIDE_TIE·h of a particle's middle plane counts as in front,
#: so that fluid on that plane (0 up to round-off) is never split between the two states
SIDE_TIE = 1e-9

# Template switches. These values only let the templates run as plain Python (in tests or a
# debugger); each specialised copy made by fluid.specialise sets its own.
DIM = 2
CELL_REACH = 1
KERNEL_ID = 0
VISCOSITY_ID = VISCOSITY_ARTIFICIAL
DIFFUSION_ID = DIFFUSION_NONE
XSPH_ON = 0
DBC_WALLS = 0
SHIFTING_ON = 0
TWO_SIDED = 0
LINEAR_NO_SLIP = 0
PERIODIC_X = 0
PERIODIC_Y = 0
PERIODIC_Z = 0


def fluid_rates(
    active, position, velocity, velocity_viscous, density, pressure, sound, mass, kind, tau,
    cell_index, order, cell_start, nx, ny, nz, period,
    h, alpha_d, rho0, b_coeff, gamma, c0, alpha, nu, delta, gravity, body_acceleration, w_dp,
    acceleration, density_rate, xsph_velocity, max_mu, neighbour_count,
    concentration_gradient, position_divergence,
    side_normal, side_offset, back_pressure, back_density, back_velocity_viscous,
):
    r"""Momentum, continuity and XSPH rates of every particle (paper eqs. 5, 7, 13).

    .. math::
        \frac{dρ_a}{dt} = \sum_b m_b\, v_{ab}·∇_a W_{ab} + D_a,\qquad
        \frac{dv_a}{dt} = -\sum_b m_b\left(\frac{P_a}{ρ_a^2} + \frac{P_b}{ρ_b^2} + Π_{ab}\right)
        ∇_a W_{ab} + g,\qquad
        \hat v_a = \sum_b \frac{m_b}{\bar ρ_{ab}} v_{ba} W_{ab}

    ``velocity_viscous`` is the velocity that b presents in the viscous term: the fluid's own,
    for walls and bodies the no-slip velocity extrapolated by :func:`adami_wall_state`, for
    buffer particles their own. With the SPS model the momentum equation also carries
    :math:`\sum_b m_b (τ_a/ρ_a^2 + τ_b/ρ_b^2)·∇_a W_{ab}` with τ from :func:`sps_stress_state`.
    ``gravity`` enters the hydrostatic part of the density diffusion; ``body_acceleration``
    (gravity plus any driving body force) is the external acceleration.

    Boundary particles get a density rate only with DBC walls (Crespo et al. 2007), from their
    fluid neighbours. ``max_mu`` holds max_b |h v_ab·x_ab/(r²+η²)| for the time step, and
    ``neighbour_count`` the number of neighbours inside the support. With particle shifting
    the loop also writes the concentration gradient ∇C_a of Lind et al. (2012) (see
    :func:`fluid.equations.shifting_weight`) and the divergence of position
    :math:`∇·r_a = -\sum_b V_b\, x_{ab}·∇_a W_{ab}`, which is about DIM inside the fluid and
    falls near a free surface.

    Only the particles listed in ``active`` (the fluid, plus the boundary with DBC walls) are
    computed; the loop runs over that list so that the threads share the work evenly.

    With ``TWO_SIDED`` a fluid particle behind a wall particle's middle plane,
    n_b·(x_a − x_b) + s_b < −ε, meets it in the state extrapolated from behind
    (``back_pressure``, ``back_density``, ``back_velocity_viscous``; see
    :func:`adami_wall_state`).
    """
    dim = DIM
    reach_z = CELL_REACH if DIM == 3 else 0
    segments = 2 * CELL_REACH + 1 if PERIODIC_X else 1
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    eta2 = 0.01 * h * h
    side_tie = SIDE_TIE * h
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
        gc0 = 0.0
        gc1 = 0.0
        gc2 = 0.0
        div_r = 0.0
        xa0 = position[a, 0]
        xa1 = position[a, 1]
        xa2 = position[a, 2] if dim == 3 else 0.0
        va0 = velocity[a, 0]
        va1 = velocity[a, 1]
        va2 = velocity[a, 2] if dim == 3 else 0.0
        cx, cy, cz = cell_coordinates(cell_index[a], nx, ny)
        for zz in range(cz - reach_z, cz + reach_z + 1):
            z = stencil_cell(zz, nz, PERIODIC_Z)
            if z < 0:
                continue
            for yy in range(cy - CELL_REACH, cy + CELL_REACH + 1):
                y = stencil_cell(yy, ny, PERIODIC_Y)
                if y < 0:
                    continue
                row = nx * (y + ny * z)
                for segment in range(segments):
                    lo, hi = row_slots(cell_start, row, cx, segment, nx, CELL_REACH, PERIODIC_X)
                    for slot in range(lo, hi):
                        b = order[slot]
                        dx0 = xa0 - position[b, 0]
                        dx1 = xa1 - position[b, 1]
                        dx2 = xa2 - position[b, 2] if dim == 3 else 0.0
                        if PERIODIC_X:
                            dx0 = minimum_image(dx0, period[0])
                        if PERIODIC_Y:
                            dx1 = minimum_image(dx1, period[1])
                        if PERIODIC_Z:
                            dx2 = minimum_image(dx2, period[2])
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
                        p_b = pressure[b]
                        behind = False
                        if TWO_SIDED:
                            if kind_b != FLUID:
                                in_front = side_normal[b, 0] * dx0 + side_normal[b, 1] * dx1
                                if dim == 3:
                                    in_front += side_normal[b, 2] * dx2
                                if in_front + side_offset[b] < -side_tie:
                                    behind = True
                                    rho_b = back_density[b]
                                    p_b = back_pressure[b]
                        # Continuity with the prescribed velocity of b (zero flux through walls).
                        dv0 = va0 - velocity[b, 0]
                        dv1 = va1 - velocity[b, 1]
                        dv2 = va2 - velocity[b, 2] if dim == 3 else 0.0
                        drho += m_b * (dv0 * g0 + dv1 * g1 + dv2 * g2)
                        if kind_a != FLUID:
                            continue
                        if SHIFTING_ON:
                            v_b = m_b / rho_b
                            sw = v_b * shifting_weight(
                                kernel_w(KERNEL_ID, r * inv_h, alpha_d), w_dp)
                            gc0 += sw * g0
                            gc1 += sw * g1
                            gc2 += sw * g2
                            div_r -= v_b * (dx0 * g0 + dx1 * g1 + dx2 * g2)
                        if behind:
                            dv0 = va0 - back_velocity_viscous[b, 0]
                            dv1 = va1 - back_velocity_viscous[b, 1]
                            dv2 = va2 - back_velocity_viscous[b, 2] if dim == 3 else 0.0
                        elif kind_b != FLUID:
                            dv0 = va0 - velocity_viscous[b, 0]
                            dv1 = va1 - velocity_viscous[b, 1]
                            dv2 = va2 - velocity_viscous[b, 2] if dim == 3 else 0.0
                        vdotx = dv0 * dx0 + dv1 * dx1 + dv2 * dx2
                        mu = h * vdotx * inv_r2_eta2
                        if abs(mu) > mu_max:
                            mu_max = abs(mu)
                        coeff = p_over_rho2_a + p_b / (rho_b * rho_b)
                        if VISCOSITY_ID == VISCOSITY_ARTIFICIAL:
                            coeff += artificial_viscosity(
                                vdotx, mu, 0.5 * (c_a + sound[b]), 0.5 * (rho_a + rho_b), alpha
                            )
                        acc0 -= m_b * coeff * g0
                        acc1 -= m_b * coeff * g1
                        acc2 -= m_b * coeff * g2
                        if VISCOSITY_ID != VISCOSITY_ARTIFICIAL:
                            xdotdw = dx0 * g0 + dx1 * g1 + dx2 * g2
                            lam = laminar_viscosity_factor(xdotdw, r2, h, rho_a, rho_b, m_b, nu)
                            acc0 += lam * dv0
                            acc1 += lam * dv1
                            acc2 += lam * dv2
                        if VISCOSITY_ID == VISCOSITY_SPS:
                            ia = 1.0 / (rho_a * rho_a)
                            ib = 1.0 / (rho_b * rho_b)
                            sxx = m_b * (tau[a, 0] * ia + tau[b, 0] * ib)
                            syy = m_b * (tau[a, 1] * ia + tau[b, 1] * ib)
                            sxy = m_b * (tau[a, 3] * ia + tau[b, 3] * ib)
                            acc0 += sxx * g0 + sxy * g1
                            acc1 += sxy * g0 + syy * g1
                            if dim == 3:
                                szz = m_b * (tau[a, 2] * ia + tau[b, 2] * ib)
                                sxz = m_b * (tau[a, 4] * ia + tau[b, 4] * ib)
                                syz = m_b * (tau[a, 5] * ia + tau[b, 5] * ib)
                                acc0 += sxz * g2
                                acc1 += syz * g2
                                acc2 += sxz * g0 + syz * g1 + szz * g2
                        if kind_b == FLUID:
                            if DIFFUSION_ID != 0:
                                xdotdw = dx0 * g0 + dx1 * g1 + dx2 * g2
                                drho_ba = rho_b - rho_a
                                if DIFFUSION_ID == DIFFUSION_FOURTAKAS:
                                    gdotx = gravity[0] * dx0 + gravity[1] * dx1
                                    if dim == 3:
                                        gdotx += gravity[2] * dx2
                                    # Fourtakas' ρ^H_ba, taken about a's own pressure: exact
                                    # for a fluid at rest at any depth (see equations.py).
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
            acceleration[a, 0] = acc0 + body_acceleration[0]
            acceleration[a, 1] = acc1 + body_acceleration[1]
            if dim == 3:
                acceleration[a, 2] = acc2 + body_acceleration[2]
            if XSPH_ON:
                xsph_velocity[a, 0] = xs0
                xsph_velocity[a, 1] = xs1
                if dim == 3:
                    xsph_velocity[a, 2] = xs2
            if SHIFTING_ON:
                concentration_gradient[a, 0] = gc0
                concentration_gradient[a, 1] = gc1
                if dim == 3:
                    concentration_gradient[a, 2] = gc2
                position_divergence[a] = div_r


def adami_wall_state(
    boundary, position, velocity, density, pressure, kind, wall_acceleration,
    cell_index, order, cell_start, nx, ny, nz, period,
    h, alpha_d, rho0, b_coeff, gamma, gravity, no_slip, velocity_viscous, p_background,
    side_normal, side_offset, side, wall_pressure, wall_density,
    wall_normal, wall_depth, reach_floor, mass, wall_volume,
):
    r"""Generalised wall boundary of Adami, Hu & Adams (2012), eqs. 22–23 and 27.

    For each wall or body particle w, from its fluid neighbours f (buffer particles count as
    fluid here, so that walls running through the buffers see the flow):

    .. math::
        P_w = \frac{\sum_f P_f W_{wf} + (g - a_w)·\sum_f ρ_f x_{wf} W_{wf}}{\sum_f W_{wf}},
        \qquad ρ_w = ρ_0 (1 + P_w/B)^{1/γ},\qquad
        \tilde v_w = \frac{\sum_f v_f W_{wf}}{\sum_f W_{wf}}

    The density follows the EOS from P_w − ``p_background`` (the fluid's pressures carry the
    background pressure). The viscous term then sees the wall move at 2 v_w − ṽ_w where
    ``no_slip[w]`` is 1, or at
    v_w (free slip).

    With ``LINEAR_NO_SLIP`` the no-slip velocity is instead the linear extension of the
    fluid's profile through the wall surface,

    .. math::
        v^{visc}_w = v_w + \frac{d_w}{\max(\bar s_w, s_{min})}\,(v_w - \tilde v_w),\qquad
        \bar s_w = n_w·(\bar x_w - x_w) - d_w,\quad
        \bar x_w = \frac{\sum_f x_f W_{wf}}{\sum_f W_{wf}},

    with d_w = ``wall_depth[w]`` the particle's depth below the surface, n_w =
    ``wall_normal[w]`` the unit normal into the fluid and s_min = ``reach_floor``. Adami's
    2 v_w − ṽ_w puts the mirror image of ṽ_w at depth s̄_w, where it belongs at depth d_w:
    ṽ_w, a Shepard mean, is the value of a linear profile at x̄_w exactly, so the ratio
    d_w/s̄_w makes the extension exact for a linear shear flow at any h/dp. This is the per
    wall particle form of Morris et al.'s (1997, J. Comput. Phys. 136, 214, eq. 31) pairwise
    v_B = −(d_B/d_A) v_A. A particle with d_w = 0 (no frame: an obstacle box, a two-sided
    body) keeps Adami's. Writes ``wall_pressure``, ``wall_density`` and ``velocity_viscous`` of the
    particles listed in ``boundary`` (the fluid's entries are never read, so the front side
    passes the particles' own ``pressure`` and ``density`` arrays here).

    Two-sided bodies (``TWO_SIDED``): a body thinner than twice the kernel support has fluid
    on both of its faces inside one wall particle's support, and the sums above would mix the
    two faces' pressures, short-circuiting the pressure difference across the body. With
    ``side`` = +1 only the fluid with n_w·(x_f − x_w) + s_w ≥ −ε is summed (n_w =
    ``side_normal[w]``, the outward normal of the face w serves, and s_w = ``side_offset[w]``
    its distance to the body's middle plane, so that the split runs through the middle of the
    body; n_w = 0 for walls and one-sided bodies, which then see all their fluid), with
    ``side`` = −1 only the fluid behind, n_w·(x_f − x_w) + s_w < −ε (ε = ``SIDE_TIE``·h:
    fluid on the plane is in front whatever the round-off). Each
    fluid particle then meets every wall particle in the state extrapolated from its own side
    (:func:`fluid_rates`, :func:`body_forces`), as a one-sided wall of full thickness would
    present it (Adami et al. assume a wall at least as thick as the support; this per-side
    extrapolation is sphfsi's extension for thinner ones). A cylinder wider than twice the
    support has no fluid behind the plane through its axis inside any particle's support, so
    its front state is the one-sided one, bit for bit.

    With ``wall_volume`` V > 0 (``walls.constant_volume``) the particle's mass becomes
    m_w = ρ_w V, so that its volume m_w/ρ_w in the pair terms stays V = dp^dim, the space it
    holds on its fixed lattice. With the runs' fixed mass m_w = ρ0 V instead, the volume
    shrinks by ρ0/ρ_w ≈ 1 − (P_w − P_b)/(ρ0 c0²) where the wall is pressed, and the pressure
    force it carries with it: 1.19 % of the DFG 2D-1 pressure drag at c0 = 10 U_max on a
    frozen exact pressure field (tests/test_flow_reference.py). In a run the fluid makes up
    for it (the DFG runs' cD moves by under 0.2 %). Adami et al. (2012) write their wall terms
    with volumes, which is this form. ``wall_volume`` = 0 leaves ``mass`` untouched.
    """
    dim = DIM
    reach_z = CELL_REACH if DIM == 3 else 0
    segments = 2 * CELL_REACH + 1 if PERIODIC_X else 1
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    side_tie = SIDE_TIE * h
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
        sx0 = 0.0
        sx1 = 0.0
        sx2 = 0.0
        cx, cy, cz = cell_coordinates(cell_index[w], nx, ny)
        for zz in range(cz - reach_z, cz + reach_z + 1):
            z = stencil_cell(zz, nz, PERIODIC_Z)
            if z < 0:
                continue
            for yy in range(cy - CELL_REACH, cy + CELL_REACH + 1):
                y = stencil_cell(yy, ny, PERIODIC_Y)
                if y < 0:
                    continue
                row = nx * (y + ny * z)
                for segment in range(segments):
                    lo, hi = row_slots(cell_start, row, cx, segment, nx, CELL_REACH, PERIODIC_X)
                    for slot in range(lo, hi):
                        f = order[slot]
                        kind_f = kind[f]
                        if kind_f != FLUID and kind_f != INFLOW and kind_f != OUTFLOW:
                            continue
                        dx0 = position[w, 0] - position[f, 0]
                        dx1 = position[w, 1] - position[f, 1]
                        dx2 = position[w, 2] - position[f, 2] if dim == 3 else 0.0
                        if PERIODIC_X:
                            dx0 = minimum_image(dx0, period[0])
                        if PERIODIC_Y:
                            dx1 = minimum_image(dx1, period[1])
                        if PERIODIC_Z:
                            dx2 = minimum_image(dx2, period[2])
                        r2 = dx0 * dx0 + dx1 * dx1 + dx2 * dx2
                        if r2 >= support2:
                            continue
                        if TWO_SIDED:
                            # dx is x_w − x_f: the fluid is in front where
                            # n_w·dx − offset_w ≤ tie.
                            in_front = side_normal[w, 0] * dx0 + side_normal[w, 1] * dx1
                            if dim == 3:
                                in_front += side_normal[w, 2] * dx2
                            if (in_front - side_offset[w] <= side_tie) != (side > 0):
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
                        if LINEAR_NO_SLIP:
                            sx0 += dx0 * wwf
                            sx1 += dx1 * wwf
                            sx2 += dx2 * wwf
        if sum_w > 0.0:
            ga0 = gravity[0] - wall_acceleration[w, 0]
            ga1 = gravity[1] - wall_acceleration[w, 1]
            body = ga0 * sum_rx0 + ga1 * sum_rx1
            if dim == 3:
                body += (gravity[2] - wall_acceleration[w, 2]) * sum_rx2
            p_w = (sum_p + body) / sum_w
            wall_pressure[w] = p_w
            wall_density[w] = tait_density(p_w - p_background, rho0, b_coeff, gamma)
            if wall_volume > 0.0:
                mass[w] = wall_density[w] * wall_volume
            depth = wall_depth[w] if LINEAR_NO_SLIP else 0.0
            if no_slip[w] and depth > 0.0:
                # x_w − x̄_w = Σ dx W / Σ W, so n·(x̄_w − x_w) = −n·Σ dx W / Σ W.
                towards = wall_normal[w, 0] * sx0 + wall_normal[w, 1] * sx1
                if dim == 3:
                    towards += wall_normal[w, 2] * sx2
                reach = max(-towards / sum_w - depth, reach_floor)
                ratio = depth / reach
                velocity_viscous[w, 0] = velocity[w, 0] + ratio * (velocity[w, 0] - sv0 / sum_w)
                velocity_viscous[w, 1] = velocity[w, 1] + ratio * (velocity[w, 1] - sv1 / sum_w)
                if dim == 3:
                    velocity_viscous[w, 2] = velocity[w, 2] + ratio * (
                        velocity[w, 2] - sv2 / sum_w)
            elif no_slip[w]:
                velocity_viscous[w, 0] = 2.0 * velocity[w, 0] - sv0 / sum_w
                velocity_viscous[w, 1] = 2.0 * velocity[w, 1] - sv1 / sum_w
                if dim == 3:
                    velocity_viscous[w, 2] = 2.0 * velocity[w, 2] - sv2 / sum_w
            else:
                for k in range(dim):
                    velocity_viscous[w, k] = velocity[w, k]
        else:
            wall_pressure[w] = p_background
            wall_density[w] = rho0
            if wall_volume > 0.0:
                mass[w] = rho0 * wall_volume
            for k in range(dim):
                velocity_viscous[w, k] = velocity[w, k]


def sps_stress_state(
    active, position, velocity, velocity_viscous, density, mass, kind,
    cell_index, order, cell_start, nx, ny, nz, period,
    h, alpha_d, dp, smagorinsky, blin, tau, eddy_viscosity,
):
    r"""The SPS stress τ_a of each fluid particle (Dalrymple & Rogers 2006), in Pa.

    The velocity gradient is :math:`∂_j v_{i,a} = \sum_b V_b (v_{i,b} - v_{i,a}) ∂_j W_{ab}`
    (walls and bodies with their no-slip velocity), the strain rate
    :math:`S_{ij} = (∂_j v_i + ∂_i v_j)/2`, and τ follows
    :func:`fluid.equations.sps_stress` with ν_t from
    :func:`fluid.equations.smagorinsky_viscosity`. ``tau`` holds (xx, yy, zz, xy, xz, yz).
    """
    dim = DIM
    reach_z = CELL_REACH if DIM == 3 else 0
    segments = 2 * CELL_REACH + 1 if PERIODIC_X else 1
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    for slot_a in prange(active.shape[0]):
        a = active[slot_a]
        if kind[a] != FLUID:
            continue
        xa0 = position[a, 0]
        xa1 = position[a, 1]
        xa2 = position[a, 2] if dim == 3 else 0.0
        va0 = velocity[a, 0]
        va1 = velocity[a, 1]
        va2 = velocity[a, 2] if dim == 3 else 0.0
        # grad[i][j] = ∂_j v_i
        g00 = 0.0
        g01 = 0.0
        g02 = 0.0
        g10 = 0.0
        g11 = 0.0
        g12 = 0.0
        g20 = 0.0
        g21 = 0.0
        g22 = 0.0
        cx, cy, cz = cell_coordinates(cell_index[a], nx, ny)
        for zz in range(cz - reach_z, cz + reach_z + 1):
            z = stencil_cell(zz, nz, PERIODIC_Z)
            if z < 0:
                continue
            for yy in range(cy - CELL_REACH, cy + CELL_REACH + 1):
                y = stencil_cell(yy, ny, PERIODIC_Y)
                if y < 0:
                    continue
                row = nx * (y + ny * z)
                for segment in range(segments):
                    lo, hi = row_slots(cell_start, row, cx, segment, nx, CELL_REACH, PERIODIC_X)
                    for slot in range(lo, hi):
                        b = order[slot]
                        dx0 = xa0 - position[b, 0]
                        dx1 = xa1 - position[b, 1]
                        dx2 = xa2 - position[b, 2] if dim == 3 else 0.0
                        if PERIODIC_X:
                            dx0 = minimum_image(dx0, period[0])
                        if PERIODIC_Y:
                            dx1 = minimum_image(dx1, period[1])
                        if PERIODIC_Z:
                            dx2 = minimum_image(dx2, period[2])
                        r2 = dx0 * dx0 + dx1 * dx1 + dx2 * dx2
                        if r2 >= support2 or b == a:
                            continue
                        r = math.sqrt(r2)
                        f = kernel_dw_dr(KERNEL_ID, r * inv_h, h, alpha_d) / r
                        v_b = mass[b] / density[b]
                        if kind[b] == FLUID:
                            d0 = velocity[b, 0] - va0
                            d1 = velocity[b, 1] - va1
                            d2 = velocity[b, 2] - va2 if dim == 3 else 0.0
                        else:
                            d0 = velocity_viscous[b, 0] - va0
                            d1 = velocity_viscous[b, 1] - va1
                            d2 = velocity_viscous[b, 2] - va2 if dim == 3 else 0.0
                        s0 = v_b * f * dx0
                        s1 = v_b * f * dx1
                        s2 = v_b * f * dx2
                        g00 += d0 * s0
                        g01 += d0 * s1
                        g10 += d1 * s0
                        g11 += d1 * s1
                        if dim == 3:
                            g02 += d0 * s2
                            g12 += d1 * s2
                            g20 += d2 * s0
                            g21 += d2 * s1
                            g22 += d2 * s2
        sxx = g00
        syy = g11
        szz = g22
        sxy = 0.5 * (g01 + g10)
        sxz = 0.5 * (g02 + g20)
        syz = 0.5 * (g12 + g21)
        strain2 = 2.0 * (sxx * sxx + syy * syy + szz * szz
                         + 2.0 * (sxy * sxy + sxz * sxz + syz * syz))
        norm = math.sqrt(strain2)
        nu_t = smagorinsky_viscosity(norm, smagorinsky, dp)
        third = (sxx + syy + szz) / 3.0
        rho = density[a]
        tau[a, 0] = sps_stress(sxx, third, 1.0, nu_t, norm, blin, dp, rho)
        tau[a, 1] = sps_stress(syy, third, 1.0, nu_t, norm, blin, dp, rho)
        tau[a, 2] = sps_stress(szz, third, 1.0, nu_t, norm, blin, dp, rho) if dim == 3 else 0.0
        tau[a, 3] = sps_stress(sxy, third, 0.0, nu_t, norm, blin, dp, rho)
        tau[a, 4] = sps_stress(sxz, third, 0.0, nu_t, norm, blin, dp, rho)
        tau[a, 5] = sps_stress(syz, third, 0.0, nu_t, norm, blin, dp, rho)
        eddy_viscosity[a] = nu_t


def open_boundary_state(
    buffer, position, velocity, velocity_viscous, density, mass, kind,
    order, cell_start, origin, cell_size, nx, ny, nz, period,
    inlet_x, outlet_x, h, alpha_d,
):
    r"""Buffer particles of the open boundaries, from the fluid at their mirror points.

    Each buffer particle i at x_i has a mirror node x_m reflected through its face (the inlet
    plane x = ``inlet_x`` for inflow, x = ``outlet_x`` for outflow) into the fluid, as in
    Tafuni et al. (2018). A Shepard interpolation of the fluid there,
    :math:`\langle φ\rangle_m = \sum_f φ_f V_f W_{mf} / \sum_f V_f W_{mf}`, gives a
    zero-gradient extrapolation across the face (Tafuni's zeroth-order variant):

    - inflow: the velocity is prescribed (set by the caller), the density is extrapolated;
    - outflow: the velocity is extrapolated; the caller then sets the pressure
      (:meth:`fluid.open_boundaries.OpenBoundaries.extrapolate`).

    Buffer particles present their own velocity to the viscous term.
    """
    dim = DIM
    reach_z = CELL_REACH if DIM == 3 else 0
    segments = 2 * CELL_REACH + 1 if PERIODIC_X else 1
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    shape0 = nx
    for slot_i in prange(buffer.shape[0]):
        i = buffer[slot_i]
        inflow = kind[i] == INFLOW
        face = inlet_x if inflow else outlet_x
        m0 = 2.0 * face - position[i, 0]
        m1 = position[i, 1]
        m2 = position[i, 2] if dim == 3 else 0.0
        cx = int(math.floor((m0 - origin[0]) / cell_size[0]))
        cy = int(math.floor((m1 - origin[1]) / cell_size[1]))
        cz = int(math.floor((m2 - origin[2]) / cell_size[2])) if dim == 3 else 0
        cx = min(max(cx, 0), shape0 - 1)
        cy = cy % ny if PERIODIC_Y else min(max(cy, 0), ny - 1)
        cz = cz % nz if PERIODIC_Z else min(max(cz, 0), nz - 1)
        den = 0.0
        s_rho = 0.0
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for zz in range(cz - reach_z, cz + reach_z + 1):
            z = stencil_cell(zz, nz, PERIODIC_Z)
            if z < 0:
                continue
            for yy in range(cy - CELL_REACH, cy + CELL_REACH + 1):
                y = stencil_cell(yy, ny, PERIODIC_Y)
                if y < 0:
                    continue
                row = nx * (y + ny * z)
                for segment in range(segments):
                    lo, hi = row_slots(cell_start, row, cx, segment, nx, CELL_REACH, PERIODIC_X)
                    for slot in range(lo, hi):
                        f = order[slot]
                        if kind[f] != FLUID:
                            continue
                        dx0 = m0 - position[f, 0]
                        dx1 = m1 - position[f, 1]
                        dx2 = m2 - position[f, 2] if dim == 3 else 0.0
                        if PERIODIC_Y:
                            dx1 = minimum_image(dx1, period[1])
                        if PERIODIC_Z:
                            dx2 = minimum_image(dx2, period[2])
                        r2 = dx0 * dx0 + dx1 * dx1 + dx2 * dx2
                        if r2 >= support2:
                            continue
                        wv = kernel_w(KERNEL_ID, math.sqrt(r2) * inv_h, alpha_d) * (
                            mass[f] / density[f])
                        den += wv
                        s_rho += density[f] * wv
                        s0 += velocity[f, 0] * wv
                        s1 += velocity[f, 1] * wv
                        if dim == 3:
                            s2 += velocity[f, 2] * wv
        if inflow:
            if den > 0.0:
                density[i] = s_rho / den
        elif den > 0.0:
            velocity[i, 0] = s0 / den
            velocity[i, 1] = s1 / den
            if dim == 3:
                velocity[i, 2] = s2 / den
        for k in range(dim):
            velocity_viscous[i, k] = velocity[i, k]


def body_forces(
    members, position, velocity, velocity_viscous, density, pressure, sound, mass, kind, tau,
    cell_index, order, cell_start, nx, ny, nz, period,
    h, alpha_d, alpha, nu, p_background, pressure_force, viscous_force,
    side_normal, side_offset, back_pressure, back_density, back_velocity_viscous,
):
    r"""Force of the fluid on each body particle w: minus the fluid's momentum rate from w.

    The fluid particle f gains :math:`m_f\,dv_f/dt|_w` from w in :func:`fluid_rates`; by
    Newton's third law w receives

    .. math::
        F_w = \sum_f m_f m_w\left(\frac{P_f}{ρ_f^2} + \frac{P_w}{ρ_w^2}\right)∇_f W_{fw}
        \;+\; \sum_f m_f\left[m_w Π_{fw}∇_f W_{fw} - λ_{fw}(v_f - \tilde v_w)
        - m_w \frac{τ_f}{ρ_f^2}·∇_f W_{fw}\right]

    split into its pressure part (the first sum) and its viscous part (artificial or laminar
    viscosity and SPS stress), so that the body force is what the fluid felt. Pressures enter
    as gauge pressures P − ``p_background``: a uniform pressure exerts no net force on a closed
    body, and leaving it in would add the discretisation error of that null integral.
    With ``TWO_SIDED``, the fluid behind w's face meets w's back state, as in
    :func:`fluid_rates`.
    """
    dim = DIM
    reach_z = CELL_REACH if DIM == 3 else 0
    segments = 2 * CELL_REACH + 1 if PERIODIC_X else 1
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    eta2 = 0.01 * h * h
    side_tie = SIDE_TIE * h
    for slot_w in prange(members.shape[0]):
        w = members[slot_w]
        rho_w_front = density[w]
        p_over_rho2_w_front = (pressure[w] - p_background) / (rho_w_front * rho_w_front)
        rho_w_back = rho_w_front
        p_over_rho2_w_back = p_over_rho2_w_front
        if TWO_SIDED:
            rho_w_back = back_density[w]
            p_over_rho2_w_back = (back_pressure[w] - p_background) / (rho_w_back * rho_w_back)
        m_w = mass[w]
        fp0 = 0.0
        fp1 = 0.0
        fp2 = 0.0
        fv0 = 0.0
        fv1 = 0.0
        fv2 = 0.0
        cx, cy, cz = cell_coordinates(cell_index[w], nx, ny)
        for zz in range(cz - reach_z, cz + reach_z + 1):
            z = stencil_cell(zz, nz, PERIODIC_Z)
            if z < 0:
                continue
            for yy in range(cy - CELL_REACH, cy + CELL_REACH + 1):
                y = stencil_cell(yy, ny, PERIODIC_Y)
                if y < 0:
                    continue
                row = nx * (y + ny * z)
                for segment in range(segments):
                    lo, hi = row_slots(cell_start, row, cx, segment, nx, CELL_REACH, PERIODIC_X)
                    for slot in range(lo, hi):
                        f = order[slot]
                        if kind[f] != FLUID:
                            continue
                        dx0 = position[f, 0] - position[w, 0]
                        dx1 = position[f, 1] - position[w, 1]
                        dx2 = position[f, 2] - position[w, 2] if dim == 3 else 0.0
                        if PERIODIC_X:
                            dx0 = minimum_image(dx0, period[0])
                        if PERIODIC_Y:
                            dx1 = minimum_image(dx1, period[1])
                        if PERIODIC_Z:
                            dx2 = minimum_image(dx2, period[2])
                        r2 = dx0 * dx0 + dx1 * dx1 + dx2 * dx2
                        if r2 >= support2:
                            continue
                        r = math.sqrt(r2)
                        g = kernel_dw_dr(KERNEL_ID, r * inv_h, h, alpha_d) / r
                        g0 = g * dx0
                        g1 = g * dx1
                        g2 = g * dx2
                        rho_w = rho_w_front
                        p_over_rho2_w = p_over_rho2_w_front
                        vv0 = velocity_viscous[w, 0]
                        vv1 = velocity_viscous[w, 1]
                        vv2 = velocity_viscous[w, 2] if dim == 3 else 0.0
                        if TWO_SIDED:
                            in_front = side_normal[w, 0] * dx0 + side_normal[w, 1] * dx1
                            if dim == 3:
                                in_front += side_normal[w, 2] * dx2
                            if in_front + side_offset[w] < -side_tie:
                                rho_w = rho_w_back
                                p_over_rho2_w = p_over_rho2_w_back
                                vv0 = back_velocity_viscous[w, 0]
                                vv1 = back_velocity_viscous[w, 1]
                                vv2 = back_velocity_viscous[w, 2] if dim == 3 else 0.0
                        rho_f = density[f]
                        m_f = mass[f]
                        mm = m_f * m_w
                        cp = mm * ((pressure[f] - p_background) / (rho_f * rho_f)
                                   + p_over_rho2_w)
                        fp0 += cp * g0
                        fp1 += cp * g1
                        fp2 += cp * g2
                        dv0 = velocity[f, 0] - vv0
                        dv1 = velocity[f, 1] - vv1
                        dv2 = velocity[f, 2] - vv2
                        if VISCOSITY_ID == VISCOSITY_ARTIFICIAL:
                            vdotx = dv0 * dx0 + dv1 * dx1 + dv2 * dx2
                            mu = h * vdotx / (r2 + eta2)
                            pi = artificial_viscosity(vdotx, mu, 0.5 * (sound[f] + sound[w]),
                                                      0.5 * (rho_f + rho_w), alpha)
                            fv0 += mm * pi * g0
                            fv1 += mm * pi * g1
                            fv2 += mm * pi * g2
                        else:
                            xdotdw = dx0 * g0 + dx1 * g1 + dx2 * g2
                            lam = m_f * laminar_viscosity_factor(xdotdw, r2, h, rho_f, rho_w,
                                                                 m_w, nu)
                            fv0 -= lam * dv0
                            fv1 -= lam * dv1
                            fv2 -= lam * dv2
                        if VISCOSITY_ID == VISCOSITY_SPS:
                            i_f = mm / (rho_f * rho_f)
                            fv0 -= i_f * (tau[f, 0] * g0 + tau[f, 3] * g1 + tau[f, 4] * g2)
                            fv1 -= i_f * (tau[f, 3] * g0 + tau[f, 1] * g1 + tau[f, 5] * g2)
                            fv2 -= i_f * (tau[f, 4] * g0 + tau[f, 5] * g1 + tau[f, 2] * g2)
        pressure_force[slot_w, 0] = fp0
        pressure_force[slot_w, 1] = fp1
        viscous_force[slot_w, 0] = fv0
        viscous_force[slot_w, 1] = fv1
        if dim == 3:
            pressure_force[slot_w, 2] = fp2
            viscous_force[slot_w, 2] = fv2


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


_HELPERS = ("fluid.kernels", "fluid.equations", "fluid.neighbours", "fluid.particles")


def _loop_constants(dim: int, kernel_id: int, periodic: tuple[bool, ...],
                    two_sided: bool | None = None) -> dict[str, int]:
    """The switches every loop shares; ``TWO_SIDED`` only for the loops that read it."""
    flags = [int(bool(p)) for p in periodic] + [0] * (3 - len(periodic))
    constants = {"DIM": dim, "CELL_REACH": cell_reach(dim), "KERNEL_ID": kernel_id,
                 "PERIODIC_X": flags[0], "PERIODIC_Y": flags[1], "PERIODIC_Z": flags[2]}
    if two_sided is not None:
        constants["TWO_SIDED"] = int(two_sided)
    return constants


def fluid_rates_kernel(dim: int, kernel_id: int, viscosity_id: int, diffusion_id: int,
                       xsph_on: bool, dbc_walls: bool, shifting_on: bool = False,
                       periodic: tuple[bool, ...] = (), two_sided: bool = False):
    """The :func:`fluid_rates` loop specialised for one dimension and choice of physics."""
    constants = _loop_constants(dim, kernel_id, periodic, two_sided)
    constants.update({"VISCOSITY_ID": viscosity_id, "DIFFUSION_ID": diffusion_id,
                      "XSPH_ON": int(xsph_on), "DBC_WALLS": int(dbc_walls),
                      "SHIFTING_ON": int(shifting_on)})
    return specialise(fluid_rates, constants, helper_modules=_HELPERS)


def adami_wall_kernel(dim: int, kernel_id: int, periodic: tuple[bool, ...] = (),
                      two_sided: bool = False, linear_no_slip: bool = False):
    """The :func:`adami_wall_state` loop specialised for one dimension and kernel, and for
    Adami's no-slip velocity or its linear extension."""
    constants = _loop_constants(dim, kernel_id, periodic, two_sided)
    constants["LINEAR_NO_SLIP"] = int(linear_no_slip)
    return specialise(adami_wall_state, constants, helper_modules=_HELPERS)


def sps_stress_kernel(dim: int, kernel_id: int, periodic: tuple[bool, ...] = ()):
    """The :func:`sps_stress_state` loop specialised for one dimension and kernel."""
    return specialise(sps_stress_state, _loop_constants(dim, kernel_id, periodic),
                      helper_modules=_HELPERS)


def open_boundary_kernel(dim: int, kernel_id: int, periodic: tuple[bool, ...] = ()):
    """The :func:`open_boundary_state` loop specialised for one dimension and kernel."""
    return specialise(open_boundary_state, _loop_constants(dim, kernel_id, periodic),
                      helper_modules=_HELPERS)


def body_forces_kernel(dim: int, kernel_id: int, viscosity_id: int,
                       periodic: tuple[bool, ...] = (), two_sided: bool = False):
    """The :func:`body_forces` loop specialised for one dimension, kernel and viscosity."""
    constants = _loop_constants(dim, kernel_id, periodic, two_sided)
    constants["VISCOSITY_ID"] = viscosity_id
    return specialise(body_forces, constants, helper_modules=_HELPERS)


def shepard_probe_kernel(kernel_id: int):
    """The :func:`shepard_probe` loop specialised for one kernel."""
    return specialise(shepard_probe, {"KERNEL_ID": kernel_id}, helper_modules=_HELPERS)
