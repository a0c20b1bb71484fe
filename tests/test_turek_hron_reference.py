"""The finite-element reference of Turek & Hron's cylinder with its bar
(coupling.turek_hron_reference): CFD1 (the bar rigid) and FSI1 (the bar elastic, the case's own
bar model), against the published values; and the FSI1 run's SPH load on the bar, mapped as
the coupling maps it, against that load applied where the particles are."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import REPO, recorded_reference

#: The tolerances on the published values. Set after the D/20 mesh's values were seen
#: (docstrings): the finite-element flow is within 0.5 % on drag and lift for CFD1, and FSI1
#: adds the bar model (linear, P2, against Turek & Hron's St. Venant-Kirchhoff bar) and a lift
#: that falls by about 0.44 N/m per mm of tip deflection, so that 1 % in uy is 0.5 % in lift.
CFD1_TOLERANCE = {"drag": 0.005, "lift": 0.01}
FSI1_TOLERANCE = {"uy": 0.03, "ux": 0.05, "drag": 0.005, "lift": 0.03}


@pytest.fixture(scope="module")
def bar_model():
    from coupling.turek_hron_reference import BarModel

    with tempfile.TemporaryDirectory() as scratch:
        yield BarModel(Path(scratch)), Path(scratch)


def test_turek_hron_channel_mesh_has_the_bar(tmp_path):
    import gmsh

    from coupling.turek_hron_reference import CHANNEL
    from meshes.channel import dfg_channel_msh

    path = dfg_channel_msh(tmp_path / "th.msh", body_size=0.01, far_size=0.04, **CHANNEL)
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(str(path))
        groups = {gmsh.model.getPhysicalName(d, t): t for d, t in gmsh.model.getPhysicalGroups()}
        boxes = [gmsh.model.getBoundingBox(1, int(c))
                 for c in gmsh.model.getEntitiesForPhysicalGroup(1, groups["bar"])]
    finally:
        gmsh.finalize()
    assert set(groups) == {"inflow", "outflow", "walls", "cylinder", "bar", "volume"}
    x0 = min(b[0] for b in boxes)
    assert (x0, max(b[3] for b in boxes)) == pytest.approx((0.2 + np.sqrt(0.05**2 - 0.01**2),
                                                            0.6), abs=1e-6)
    assert (min(b[1] for b in boxes), max(b[4] for b in boxes)) == pytest.approx((0.19, 0.21),
                                                                                 abs=1e-6)
    with pytest.raises(ValueError, match="bar"):
        dfg_channel_msh(tmp_path / "x.msh", body_size=0.01, far_size=0.04, bar_tip_x=2.6)


def test_cfd1_rigid_bar_matches_turek_hron(bar_model):
    """CFD1 at D/20 on the body (the coarsest level). Measured: drag 14.286 N/m (-0.03 %)
    and lift 1.1138 N/m (-0.46 %) against 14.29 and 1.119; the bar's own lift 0.638 N/m and
    root moment 0.0719 N m/m; the static tip deflection that load gives on the case's bar
    1.560 mm. The bar's strips add up to its force and the force to its part of the total."""
    from coupling.turek_hron_reference import CFD1_LEVELS, CFD1_REFERENCE, rigid_bar

    bar, scratch = bar_model
    row = rigid_bar(scratch, CFD1_LEVELS[0], bar)
    for key, tolerance in CFD1_TOLERANCE.items():
        assert row[f"{key}_n_m"] == pytest.approx(CFD1_REFERENCE[key], rel=tolerance), key
    strips = np.asarray(row["bar_strip_force_n_m"])
    assert strips[:, 1].sum() + strips[:, 3].sum() == pytest.approx(row["bar_fy_n_m"], rel=1e-9)
    assert strips[:, 0].sum() + strips[:, 2].sum() == pytest.approx(row["bar_fx_n_m"], rel=1e-9)
    assert 0.0 < row["bar_fy_n_m"] < row["lift_n_m"]
    assert row["tip_uy_m"] > 0.0


def test_fsi1_elastic_bar_matches_turek_hron(bar_model):
    """FSI1 at D/20 on the body: the flow on the bar bent by the case's bar model under that
    flow's load, to the fixed point (Aitken-relaxed; 6 iterations). Measured: tip uy 0.8231 mm
    (+0.27 %), ux 0.02346 mm (+3.4 %), drag 14.287 N/m (-0.06 %), lift 0.7513 N/m (-1.6 %)
    against 0.8209 mm, 0.0227 mm, 14.295 and 0.7638 N/m; at D/40 uy is +2.1 % (the bar's
    CFD1 load rises 1.4 % from D/20 to D/40, so the D/20 agreement is partly the coarse
    mesh's). So the case's bar model, given the flow's load, bends as Turek & Hron's did to
    about 2 %: the structure and the load's path into it are not what kept the SPH runs' uy
    12 % off the reference."""
    from coupling.coupling_report import FSI1_REFERENCE
    from coupling.turek_hron_reference import FSI1_LEVELS, elastic_bar

    bar, scratch = bar_model
    row = elastic_bar(scratch, FSI1_LEVELS[0], bar)
    assert row["tip_uy_m"] == pytest.approx(FSI1_REFERENCE["uy"], rel=FSI1_TOLERANCE["uy"])
    assert row["tip_ux_m"] == pytest.approx(FSI1_REFERENCE["ux"], rel=FSI1_TOLERANCE["ux"])
    for key in ("drag", "lift"):
        assert row[f"{key}_n_m"] == pytest.approx(FSI1_REFERENCE[key],
                                                  rel=FSI1_TOLERANCE[key]), key
    assert len(row["iterations"]) < 12


def test_fsi1_sph_load_maps_without_losing_the_tip_deflection(bar_model):
    """The FSI1 run's mean SPH load on the bar over 12-48 s (docs/runs/turek-hron-fsi1-48s,
    its body-surface frames, 1 s apart), mapped onto the bar's facets as the coupling maps it
    (fixed on the undeformed body, its frame at t = 0), bends the bar statically as much as
    the same particle forces applied at those points do, to within 1 % (measured 0.8274
    against 0.8279 mm; the points lump onto the nearest nodes). Built instead on the last
    frame's deflected points, as before ee12a6d, it gave 0.826 mm, against 0.833 mm for the
    forces at those points. Mapped as that run mapped it (any particle, the full linear
    basis) it gave 0.754 mm, 9 % less, which is how the run's uy came out 12 % low
    (coupling.mapping)."""
    import h5py

    from coupling.interface import InterfaceLoad
    from coupling.structure_stage import LateralSurface
    from coupling.turek_hron_reference import bar_root

    bar, _ = bar_model
    model = bar.model
    root = np.array([*bar_root(), 0.0])
    with h5py.File(REPO / "docs" / "runs" / "turek-hron-fsi1-48s" / "body_surface_flag.h5") as f:
        normals, areas = f["normal"][:], f["area"][:]
        keys = list(f["frames"])
        assert f["frames"][keys[0]].attrs["time"] == 0.0
        undeformed = f["frames"][keys[0]]["surface_position"][:]
        frames = [f["frames"][k] for k in keys
                  if 12.0 - 1e-6 <= f["frames"][k].attrs["time"] <= 48.0 + 1e-6]
        force = np.mean([frame["force"][:] for frame in frames], axis=0)
        surface = frames[-1]["surface_position"][:]
        particles = frames[-1]["particle_position"][:]
    on_bar = particles[:, 0] > root[0]

    def pad(a):
        return np.column_stack([a, np.zeros(len(a))])

    reference, bar_normals = pad(undeformed[on_bar]) - root, pad(normals[on_bar])
    load = InterfaceLoad(t=0.0, dt=0.0, points=pad(surface[on_bar]) - root, normals=bar_normals,
                         areas=areas[on_bar], traction=pad(force[on_bar]) / areas[on_bar][:, None])
    surface = LateralSurface(model)
    mapped = surface.load_mapping(reference, bar_normals).map(load)
    mapped_tip = bar.tip(model.solve_static(surface.load_vector(mapped.traction)))
    direct_tip = bar.tip(model.solve_static(model.nodal_load(reference, pad(force[on_bar]))))
    assert mapped_tip[1] == pytest.approx(direct_tip[1], rel=0.01)


def turek_hron_reference() -> dict:
    """The recorded reference (docs/runs/turek-hron-fem) where runs are reused, else a fresh
    one written there (about two minutes)."""
    from coupling.turek_hron_reference import DEFAULT_OUT, turek_hron_reference

    return recorded_reference(DEFAULT_OUT, turek_hron_reference)


@pytest.mark.validate
def test_turek_hron_reference_converges_and_matches():
    """CFD1 at D/20, D/40 and D/80 on the body, FSI1 at D/20 and D/40. Targets: the finest
    of each within the tolerances above of the published values, and CFD1's bar root moment
    moving by under 1 % over the last refinement, so that the bar's load is a reference for
    the SPH runs' base reaction (docs/validation.md)."""
    from coupling.coupling_report import FSI1_REFERENCE
    from coupling.turek_hron_reference import CFD1_REFERENCE

    reference = turek_hron_reference()
    cfd1, fsi1 = reference["cfd1"][-1], reference["fsi1"][-1]
    for key, tolerance in CFD1_TOLERANCE.items():
        assert cfd1[f"{key}_n_m"] == pytest.approx(CFD1_REFERENCE[key], rel=tolerance), key
    moments = [row["bar_root_moment_n"] for row in reference["cfd1"][-2:]]
    assert abs(moments[1] - moments[0]) < 0.01 * abs(moments[1])
    assert fsi1["tip_uy_m"] == pytest.approx(FSI1_REFERENCE["uy"], rel=FSI1_TOLERANCE["uy"])
    for key in ("drag", "lift"):
        assert fsi1[f"{key}_n_m"] == pytest.approx(FSI1_REFERENCE[key],
                                                   rel=FSI1_TOLERANCE[key]), key
