"""The DFG 2D channel with its circular cylinder (Schäfer & Turek 1996), as a fluid mesh.

Geometry: the channel [0, length] x [0, height] less the disc of ``diameter`` centred at
``center``; the benchmark's values are the defaults (2.2 x 0.41 m, D = 0.1 m at (0.2, 0.2)).
The triangles are ``body_size`` long on the cylinder and grow linearly with the distance from
it to ``far_size``, reached ``grading_distance`` away.

Named physical groups: ``inflow`` (x = 0), ``outflow`` (x = length), ``walls`` (y = 0 and
y = height), ``cylinder`` (the circle) and ``volume`` (the fluid). With ``bar_tip_x`` the body
is the Turek & Hron (2006) one instead: the cylinder with a rigid bar ``bar_thickness`` thick
behind it, centred on y = center[1], from the circle to its tip at x = ``bar_tip_x`` (their
CFD tests: 2.5 x 0.41 m, tip at 0.6, 0.02 thick); the bar's three faces are the group ``bar``
and the circle's two remaining arcs are ``cylinder``.

It meshes the *fluid*, for the finite-element reference solution of the benchmark
(:mod:`structure.flow_reference`) against which the SPH runs' split of the drag into its
pressure and viscous parts is compared.
"""

from __future__ import annotations

from pathlib import Path

import gmsh

from meshes._gmsh import add_named_groups, close, gmsh_session, mesh_and_write

GROUPS = ("inflow", "outflow", "walls", "cylinder", "bar", "volume")


def dfg_channel_msh(
    path: str | Path,
    *,
    body_size: float,
    far_size: float,
    grading_distance: float = 0.3,
    length: float = 2.2,
    height: float = 0.41,
    diameter: float = 0.1,
    center: tuple[float, float] = (0.2, 0.2),
    order: int = 2,
    bar_tip_x: float | None = None,
    bar_thickness: float = 0.02,
) -> Path:
    """Write a triangle mesh of the DFG channel around its cylinder (2D, x-y plane).

    ``order = 2`` curves the elements on the circle, so that the mesh's cylinder is round to
    O(h^3) rather than a polygon.
    """
    if not 0.0 < body_size <= far_size:
        raise ValueError(f"need 0 < body_size <= far_size, got body_size = {body_size} and "
                         f"far_size = {far_size}")
    radius = 0.5 * diameter
    cx, cy = center
    if not (radius < cx < length - radius and radius < cy < height - radius):
        raise ValueError(f"the cylinder (centre {center}, diameter {diameter}) must lie inside "
                         f"the {length} x {height} channel")
    half = 0.5 * bar_thickness
    if bar_tip_x is not None and not (cx + radius < bar_tip_x < length and 0.0 < half < radius):
        raise ValueError(f"the bar (tip at x = {bar_tip_x}, thickness {bar_thickness}) must "
                         f"start inside the cylinder, be thinner than it and end inside the "
                         f"channel (x < {length})")
    with gmsh_session("dfg_channel"):
        occ = gmsh.model.occ
        channel = occ.addRectangle(0.0, 0.0, 0.0, length, height)
        body = [(2, occ.addDisk(cx, cy, 0.0, radius, radius))]
        if bar_tip_x is not None:
            bar = occ.addRectangle(cx, cy - half, 0.0, bar_tip_x - cx, bar_thickness)
            body, _ = occ.fuse(body, [(2, bar)])
        (fluid, *_), _ = occ.cut([(2, channel)], body)
        occ.synchronize()

        named: dict[str, list[int]] = {name: [] for name in GROUPS[:-1]}
        on_body = []
        for _, tag in gmsh.model.getBoundary([fluid], oriented=False):
            x0, y0, _, x1, y1, _ = gmsh.model.getBoundingBox(1, tag)
            if close(x0, 0.0, length) and close(x1, 0.0, length):
                named["inflow"].append(tag)
            elif close(x0, length, length) and close(x1, length, length):
                named["outflow"].append(tag)
            elif close(y0, y1, height) and (close(y0, 0.0, height) or close(y0, height, height)):
                named["walls"].append(tag)
            elif bar_tip_x is not None and x1 > cx + 1.01 * radius:
                named["bar"].append(tag)
                on_body.append(tag)
            else:
                named["cylinder"].append(tag)
                on_body.append(tag)
        add_named_groups(1, named)
        add_named_groups(2, {"volume": [fluid[1]]})
        field = gmsh.model.mesh.field
        distance = field.add("Distance")
        field.setNumbers(distance, "CurvesList", on_body)
        field.setNumber(distance, "NumPointsPerCurve", 400)
        threshold = field.add("Threshold")
        field.setNumber(threshold, "InField", distance)
        field.setNumber(threshold, "SizeMin", body_size)
        field.setNumber(threshold, "SizeMax", far_size)
        field.setNumber(threshold, "DistMin", 0.0)
        field.setNumber(threshold, "DistMax", grading_distance)
        field.setAsBackgroundMesh(threshold)
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        return mesh_and_write(Path(path), 2, order)

