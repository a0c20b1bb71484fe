"""Vertical circular cylinder (solid pier or hollow pile), clamped at its base.

Geometry: axis along +z, base centre at the origin, base at z = 0 and top at z = ``length``.

Named physical groups (see :data:`GROUPS`):

=================  ====  =====================================================================
name               dim   what
=================  ====  =====================================================================
``base``           2     the bottom face z = 0 (solid disc or annulus): the clamped support
``top``            2     the top face z = length
``wetted_surface`` 2     the outer lateral surface below the still-water level (all of it when
                         there is no waterline)
``dry_surface``    2     the outer lateral surface above the still-water level (only when
                         0 < still_water_level < length)
``inner_surface``  2     the bore of a hollow pile (only when wall_thickness > 0)
``volume``         3     all the material
=================  ====  =====================================================================
"""

from __future__ import annotations

from pathlib import Path

import gmsh

from meshes._gmsh import GEOMETRY_RTOL, add_named_groups, close, gmsh_session, mesh_and_write

GROUPS = ("base", "top", "wetted_surface", "dry_surface", "inner_surface", "volume")


def cylinder_msh(
    path: str | Path,
    *,
    diameter: float,
    length: float,
    mesh_size: float,
    wall_thickness: float = 0.0,
    still_water_level: float = 0.0,
    waterline_refinement: float = 1.0,
    waterline_band: float = 0.0,
    order: int = 1,
) -> Path:
    """Write a tetrahedral mesh of a vertical cylinder with named boundary groups.

    Parameters
    ----------
    path
        Output ``.msh`` file (gmsh 4.1).
    diameter, length
        Outer diameter D and height L of the cylinder, in m.
    mesh_size
        Target element edge length h, in m.
    wall_thickness
        Wall thickness t of a hollow pile, in m; 0 gives a solid cylinder. Needs t < D/2.
    still_water_level
        Height of the still-water surface above the base, in m. A value strictly between 0 and
        ``length`` splits the lateral surface at that height into ``wetted_surface`` (below) and
        ``dry_surface`` (above); 0, or a value at or above ``length``, leaves one lateral group
        ``wetted_surface``.
    waterline_refinement
        Ratio of the element size on the waterline to ``mesh_size`` (0 < r <= 1; 1 = none).
    waterline_band
        Distance from the waterline, in m, over which the size grades back to ``mesh_size``.
    order
        Geometric order of the elements: 1 (4-node) or 2 (10-node, curved surfaces).

    Returns
    -------
    Path
        ``path``.
    """
    radius = 0.5 * diameter
    if not 0.0 <= wall_thickness < radius:
        raise ValueError(
            f"wall_thickness must be in [0, D/2) = [0, {radius}), got {wall_thickness}")
    if not 0.0 < waterline_refinement <= 1.0:
        raise ValueError(f"waterline_refinement must be in (0, 1], got {waterline_refinement}")
    split = 0.0 < still_water_level < length
    with gmsh_session("cylinder"):
        occ = gmsh.model.occ
        if split:
            pieces = [
                occ.addCylinder(0, 0, 0, 0, 0, still_water_level, radius),
                occ.addCylinder(0, 0, still_water_level, 0, 0, length - still_water_level, radius),
            ]
        else:
            pieces = [occ.addCylinder(0, 0, 0, 0, 0, length, radius)]
        volumes = [(3, p) for p in pieces]
        if wall_thickness > 0.0:
            bore = occ.addCylinder(0, 0, 0, 0, 0, length, radius - wall_thickness)
            volumes, _ = occ.cut(volumes, [(3, bore)])
        if len(volumes) > 1:
            # Conforming interface between the wet and the dry parts.
            volumes, _ = occ.fragment(volumes[:1], volumes[1:])
        occ.synchronize()

        groups: dict[str, list[int]] = {name: [] for name in GROUPS}
        groups["volume"] = [tag for _, tag in volumes]
        scale = max(length, diameter)
        for _, surface in gmsh.model.getEntities(2):
            xmin, _, zmin, xmax, _, zmax = gmsh.model.getBoundingBox(2, surface)
            if close(zmin, zmax, scale):  # a horizontal face
                if close(zmin, 0.0, scale):
                    groups["base"].append(surface)
                elif close(zmin, length, scale):
                    groups["top"].append(surface)
                # else: the internal interface at the waterline, not a boundary
                continue
            surface_radius = 0.5 * (xmax - xmin)
            if wall_thickness > 0.0 and surface_radius < radius - 0.5 * wall_thickness:
                groups["inner_surface"].append(surface)
            elif split and zmin >= still_water_level - GEOMETRY_RTOL * scale:
                groups["dry_surface"].append(surface)
            else:
                groups["wetted_surface"].append(surface)
        add_named_groups(2, {k: v for k, v in groups.items() if k != "volume"})
        add_named_groups(3, {"volume": groups["volume"]})

        gmsh.option.setNumber("Mesh.MeshSizeMax", mesh_size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.0)
        if split and waterline_refinement < 1.0 and waterline_band > 0.0:
            _refine_waterline(still_water_level, radius, mesh_size, waterline_refinement,
                              waterline_band, scale)
        return mesh_and_write(Path(path), 3, order)


def _refine_waterline(level: float, radius: float, mesh_size: float, ratio: float,
                      band: float, scale: float) -> None:
    """Grade the element size from ``ratio * mesh_size`` on the waterline circle to ``mesh_size``.

    Uses a gmsh Distance field on the outer circle(s) at z = level and a Threshold field.
    """
    curves = []
    for _, curve in gmsh.model.getEntities(1):
        xmin, _, zmin, xmax, _, zmax = gmsh.model.getBoundingBox(1, curve)
        if close(zmin, level, scale) and close(zmax, level, scale) and \
                close(0.5 * (xmax - xmin), radius, scale):
            curves.append(curve)
    field = gmsh.model.mesh.field
    distance = field.add("Distance")
    field.setNumbers(distance, "CurvesList", curves)
    field.setNumber(distance, "NumPointsPerCurve", 200)
    threshold = field.add("Threshold")
    field.setNumber(threshold, "InField", distance)
    field.setNumber(threshold, "SizeMin", ratio * mesh_size)
    field.setNumber(threshold, "SizeMax", mesh_size)
    field.setNumber(threshold, "DistMin", 0.25 * band)
    field.setNumber(threshold, "DistMax", band)
    field.setAsBackgroundMesh(threshold)
