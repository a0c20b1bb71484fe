"""Two-sided bodies: a thin plate between two pressures, and a convex body left unchanged.

A body thinner than twice the kernel support has fluid on both faces inside one wall
particle's support. The one-sided Adami extrapolation then mixes the two faces' pressures and
short-circuits the pressure difference across the body; ``bodies.<name>.two_sided`` gives each
body particle a state per face (:func:`fluid.pairloop.adami_wall_state`).
"""

from __future__ import annotations

import numpy as np
import pytest

from coupling.config import load_case
from coupling.runner import build_simulation
from fluid.equations import tait_coefficient, tait_density
from fluid.forces import BodyForces
from fluid.particles import BODY, FLUID, Particles
from fluid.simulation import SchemeParameters, Simulation

from .conftest import CASES

RHO0 = 1000.0
C0 = 10.0
GAMMA = 7.0
P_ABOVE = 300.0
P_BELOW = 500.0


def _plate_between_two_pressures(rows: int, two_sided: bool, dp: float = 0.01,
                                 columns: int = 24, fluid_rows: int = 8) -> Simulation:
    """A flat plate of ``rows`` particle rows (thickness rows·dp, centred on y = 0), periodic
    along x, with fluid at rest at P_ABOVE above it and P_BELOW below it; no gravity."""
    x = dp * (np.arange(columns) + 0.5)
    half = 0.5 * rows * dp
    plate_y = -half + dp * (np.arange(rows) + 0.5)
    above_y = half + dp * (np.arange(fluid_rows) + 0.5)
    groups = [(plate_y, BODY, 0.0), (above_y, FLUID, P_ABOVE), (-above_y, FLUID, P_BELOW)]
    b_coeff = tait_coefficient(C0, RHO0, GAMMA)
    position, kind, density = [], [], []
    for ys, k, p in groups:
        xx, yy = np.meshgrid(x, ys, indexing="ij")
        position.append(np.stack([xx.ravel(), yy.ravel()], axis=1))
        kind.append(np.full(xx.size, k, dtype=np.int8))
        density.append(np.full(xx.size, tait_density(p, RHO0, b_coeff, GAMMA)))
    position = np.concatenate(position)
    n = position.shape[0]
    particles = Particles(position=position, velocity=np.zeros((n, 2)),
                          density=np.concatenate(density), pressure=np.zeros(n),
                          mass=np.full(n, RHO0 * dp * dp), kind=np.concatenate(kind),
                          body_id=np.where(np.concatenate(kind) == BODY, 0, -1).astype(np.int32))
    scheme = SchemeParameters(dp=dp, h=2.0 * dp, rho0=RHO0, c0=C0, gamma=GAMMA,
                              gravity=(0.0, 0.0), kernel="wendland_c2", viscosity="laminar",
                              nu=1e-6, periodic=(True, False), two_sided_bodies=two_sided)
    reach = half + (fluid_rows + 1) * dp
    sim = Simulation(particles, scheme, np.array([0.0, -reach]),
                     np.array([columns * dp, reach]))
    if two_sided:
        y = sim.particles.position[sim.body_members(0), 1]
        # each row serves its nearer face, split at the mid-plane y = 0
        sim.set_two_sided(0, np.stack([np.zeros_like(y), np.sign(y)], axis=1), np.abs(y))
    sim.start()
    return sim


def _lift_fraction(sim: Simulation, columns: int = 24, dp: float = 0.01) -> float:
    """The plate's upward force over the exact one, (P_BELOW − P_ABOVE)·L per metre."""
    load = BodyForces(sim, [np.zeros(2)]).load(0)
    return float(load.force[1] / ((P_BELOW - P_ABOVE) * columns * dp))


def test_a_two_sided_plate_carries_the_pressure_difference():
    """Each face's particles take their face's pressure exactly. The reference is the same
    plate six rows thick, which fills the Wendland C2 support (2h = 4 dp) from either face:
    the textbook one-sided case, whose force is within 2 % of the exact (P_below − P_above)·L.
    Two-sided, a plate four rows thick carries that reference force to round-off, and one
    two rows thick within 5 % of it: its pair sums across a face reach 96.25 % of a full
    support's (the kernel's truncation on this lattice)."""
    reference = _lift_fraction(_plate_between_two_pressures(6, two_sided=False))
    assert abs(reference - 1.0) < 0.02
    for rows in (2, 4):
        sim = _plate_between_two_pressures(rows, two_sided=True)
        members = sim.body_members(0)
        y = sim.particles.position[members, 1]
        top = y > 0.0
        np.testing.assert_allclose(sim.particles.pressure[members][top], P_ABOVE, rtol=1e-9)
        np.testing.assert_allclose(sim.particles.pressure[members][~top], P_BELOW, rtol=1e-9)
        # the back state where the other face's fluid is inside the support (2h = 0.04 m)
        inner = np.abs(y) < 0.5 * rows * 0.01 - 0.005
        back = sim.back_pressure[members]
        np.testing.assert_allclose(back[top & inner], P_BELOW, rtol=1e-9)
        np.testing.assert_allclose(back[~top & inner], P_ABOVE, rtol=1e-9)
        fraction = _lift_fraction(sim)
        if rows == 4:
            assert fraction == pytest.approx(reference, rel=1e-9)
        else:
            assert abs(fraction / reference - 1.0) < 0.05


@pytest.mark.parametrize("rows, most", [(2, 0.8), (4, 0.97)])
def test_a_one_sided_thin_plate_short_circuits_the_difference(rows, most):
    """The defect the two-sided state removes: with one state per particle, a plate thinner
    than twice the support mixes both faces' pressures and carries less than the full-support
    force. Two rows (the Turek–Hron bar at D/10) keep about 60 % of it, four rows (at D/20)
    about 95 %."""
    reference = _lift_fraction(_plate_between_two_pressures(6, two_sided=False))
    sim = _plate_between_two_pressures(rows, two_sided=False)
    members = sim.body_members(0)
    inner_top = (sim.particles.position[members, 1] > 0.0) & (
        sim.particles.position[members, 1] < 0.5 * rows * 0.01 - 0.005)
    if rows == 2:
        inner_top = sim.particles.position[members, 1] > 0.0
    mixed = sim.particles.pressure[members][inner_top]
    assert np.all((mixed > P_ABOVE + 5.0) & (mixed < P_BELOW))
    assert _lift_fraction(sim) / reference < most


def test_two_sided_leaves_a_convex_body_bit_for_bit():
    """A cylinder whose rings fill the support has no fluid behind any of its particles'
    faces, so the two-sided state changes neither the rates nor the force."""
    sims = []
    for flag in ("false", "true"):
        cfg = load_case(CASES / "cylinder-re20",
                        ["fluid.dp=0.0125", "geometry.tank_size=[1.0,0.5]",
                         "geometry.water_size=[1.0,0.5]", "bodies.cylinder.center=[0.4,0.25]",
                         f"bodies.cylinder.two_sided={flag}"])
        sim = build_simulation(cfg)
        sim.start()
        sims.append(sim)
    one, two = sims
    assert two.two_sided and not one.two_sided
    assert np.array_equal(one.rates.acceleration, two.rates.acceleration)
    assert np.array_equal(one.rates.density_rate, two.rates.density_rate)
    members = two.body_members(0)
    assert np.all(two.back_pressure[members] == two.scheme.background_pressure)
    forces = [BodyForces(s, [np.array([0.4, 0.25])]).load(0).force for s in sims]
    assert np.array_equal(forces[0], forces[1])


def test_the_cylinder_bar_splits_at_the_bar_mid_plane():
    """The bar's face rows serve their face, split at y = cy; the tip column and the
    cylinder stay one-sided; a cylinder's rings split at the plane through the axis."""
    from fluid.bodies import cylinder_bar_2d, cylinder_rings_2d

    cx, cy, dp = 0.2, 0.2, 0.005
    body = cylinder_bar_2d((cx, cy), 0.05, dp, 4, 0.35, 0.02)
    two_sided = np.any(body.side_normal != 0.0, axis=1)
    y = body.position[:, 1]
    assert np.all(body.position[two_sided, 0] > cx + 0.04)
    np.testing.assert_array_equal(body.side_normal[two_sided, 0], 0.0)
    np.testing.assert_array_equal(body.side_normal[two_sided, 1], np.sign(y[two_sided] - cy))
    np.testing.assert_allclose(body.side_offset[two_sided], np.abs(y[two_sided] - cy))
    tip = body.position[:, 0] > body.position[:, 0].max() - 0.5 * dp
    assert not np.any(two_sided[tip])
    # every face row: a point just above the mid-plane is on the top rows' side only
    above = np.array([0.4, cy + 1e-6])
    side = np.sum(body.side_normal * (above - body.position), axis=1) + body.side_offset
    assert np.all(side[two_sided & (y > cy)] > 0.0) and np.all(side[two_sided & (y < cy)] < 0.0)
    rings = cylinder_rings_2d((cx, cy), 0.05, dp, 4)
    np.testing.assert_allclose(rings.side_offset,
                               np.linalg.norm(rings.position - [cx, cy], axis=1))
    np.testing.assert_array_equal(rings.side_normal, rings.normal)


def test_a_two_sided_checkpoint_resumes_bit_for_bit():
    """The per-face arrays travel with the checkpoint: a restored plate steps on exactly as
    the uninterrupted one; a one-sided checkpoint is refused by a two-sided run."""
    whole = _plate_between_two_pressures(2, two_sided=True)
    for _ in range(3):
        whole.step()
    arrays, attrs, extra = whole.checkpoint_state()
    arrays = {k: v.copy() for k, v in arrays.items()}
    extra = {k: v.copy() for k, v in extra.items()}
    resumed = _plate_between_two_pressures(2, two_sided=True)
    resumed.restore_state(arrays, attrs, extra)
    for _ in range(3):
        whole.step()
        resumed.step()
    assert np.array_equal(whole.particles.position, resumed.particles.position)
    assert np.array_equal(whole.back_pressure, resumed.back_pressure)
    one_sided = _plate_between_two_pressures(2, two_sided=False)
    with pytest.raises(ValueError, match="two_sided"):
        resumed.restore_state(*one_sided.checkpoint_state())
