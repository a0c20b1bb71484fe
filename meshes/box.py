"""Rectangular elastic bar and plate, in 2D (triangles) or 3D (tetrahedra).

Both are axis-aligned boxes clamped on one end face (group ``base``); they differ in which axis
is the long one, as the later FSI benchmarks use them:

* **bar** (Turek & Hron 2006 style): long along +x, from ``origin`` to ``origin + length``;
  ``base`` is the face x = x0, ``tip`` the face x = x0 + length.
* **plate** (a vertical flap, preCICE "perpendicular-flap" style): long along the vertical axis
  (+y in 2D, +z in 3D); ``base`` is the bottom face, ``top`` the upper face.

Every other boundary face is ``wetted_surface``; the cells are ``volume``.
"""

from __future__ import annotations

from pathlib import Path

import gmsh

from meshes._gmsh import add_named_groups, close, gmsh_session, mesh_and_write


def bar_msh(
    path: str | Path,
    *,
    length: float,
    thickness: float,
    mesh_size: float,
    width: float = 0.0,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    order: int = 1,
    wet_tip: bool = False,
) -> Path:
    """Write a bar along +x: ``length`` (x) by ``thickness`` (y) [by ``width`` (z) in 3D].

    ``width = 0`` gives a 2D mesh in the x-y plane. Groups: ``base`` (x = x0), ``tip``
    (x = x0 + length), ``wetted_surface`` (the other sides), ``volume``. With ``wet_tip`` the
    tip face belongs to ``wetted_surface`` instead (a flag in a flow is loaded on every face
    but its clamped root) and there is no ``tip`` group.
    """
    return _box_msh(path, (length, thickness, width), origin, mesh_size, order, axis=0,
                    end_names=("base", "wetted_surface" if wet_tip else "tip"))


def plate_msh(
    path: str | Path,
    *,
    height: float,
    thickness: float,
    mesh_size: float,
    width: float = 0.0,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    order: int = 1,
) -> Path:
    """Write a vertical plate: ``thickness`` (x) by ``height`` (y in 2D, z in 3D).

    ``width = 0`` gives a 2D plate in the x-y plane, of height along y. In 3D the plate spans
    ``width`` along y and ``height`` along z. Groups: ``base`` (bottom), ``top``,
    ``wetted_surface`` (the other sides), ``volume``.
    """
    if width > 0.0:
        size, axis = (thickness, width, height), 2
    else:
        size, axis = (thickness, height, 0.0), 1
    return _box_msh(path, size, origin, mesh_size, order, axis=axis, end_names=("base", "top"))


def _box_msh(path, size, origin, mesh_size, order, *, axis, end_names) -> Path:
    lx, ly, lz = size
    dim = 3 if lz > 0.0 else 2
    if min(size[:dim]) <= 0.0 or mesh_size <= 0.0:
        raise ValueError(f"box sides and mesh_size must be positive, got {size}, {mesh_size}")
    scale = max(size)
    with gmsh_session("box"):
        occ = gmsh.model.occ
        if dim == 3:
            cell = occ.addBox(*origin, lx, ly, lz)
        else:
            cell = occ.addRectangle(origin[0], origin[1], 0.0, lx, ly)
        occ.synchronize()
        low, high = origin[axis], origin[axis] + size[axis]
        groups: dict[str, list[int]] = {name: [] for name in (*end_names, "wetted_surface")}
        for _, facet in gmsh.model.getEntities(dim - 1):
            box = gmsh.model.getBoundingBox(dim - 1, facet)
            fmin, fmax = box[axis], box[axis + 3]
            if close(fmin, fmax, scale) and close(fmin, low, scale):
                groups[end_names[0]].append(facet)
            elif close(fmin, fmax, scale) and close(fmin, high, scale):
                groups[end_names[1]].append(facet)
            else:
                groups["wetted_surface"].append(facet)
        add_named_groups(dim - 1, groups)
        add_named_groups(dim, {"volume": [cell]})
        gmsh.option.setNumber("Mesh.MeshSizeMax", mesh_size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.0)
        return mesh_and_write(Path(path), dim, order)
