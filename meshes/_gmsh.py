"""Shared gmsh plumbing for the generators: a session, the named groups and the ``.msh`` writer.

Every generator builds an OpenCASCADE model, gives each boundary a *named* physical group
(``base``, ``wetted_surface``, ...) and one cell group ``volume``, meshes it and writes a
gmsh 4.1 ``.msh``. The solver later finds boundaries only through these names.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
from collections.abc import Iterator
from pathlib import Path

import gmsh

#: Relative tolerance to classify OpenCASCADE entities by their bounding boxes (which OCC
#: inflates by about 1e-7).
GEOMETRY_RTOL = 1e-6


_open_sessions = 0  # gmsh 4.8 has no isInitialized(): count our own nesting instead


@contextlib.contextmanager
def gmsh_session(name: str) -> Iterator[None]:
    """Open a quiet gmsh model called ``name``; finalise gmsh when the outermost session ends."""
    global _open_sessions
    if _open_sessions == 0:
        gmsh.initialize(readConfigFiles=False)
    _open_sessions += 1
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)  # deterministic meshes
    gmsh.model.add(name)
    try:
        yield
    finally:
        gmsh.model.remove()
        _open_sessions -= 1
        if _open_sessions == 0:
            gmsh.finalize()


def add_named_groups(dim: int, groups: dict[str, list[int]]) -> None:
    """Declare one physical group per name, with tags 1, 2, ... in the order given.

    Empty groups are skipped (for example ``dry_surface`` when the pier is fully wetted).
    """
    tag = 1
    for name, entities in groups.items():
        if not entities:
            continue
        gmsh.model.addPhysicalGroup(dim, sorted(entities), tag)
        gmsh.model.setPhysicalName(dim, tag, name)
        tag += 1


def min_scaled_jacobian(dim: int) -> float:
    """Smallest scaled Jacobian determinant (min J / max J within an element) over the
    current model's ``dim``-dimensional elements, from gmsh's AnalyseMeshQuality plugin;
    positive when no element is inverted."""
    gmsh.plugin.setNumber("AnalyseMeshQuality", "JacobianDeterminant", 1)
    gmsh.plugin.setNumber("AnalyseMeshQuality", "DimensionOfElements", dim)
    gmsh.plugin.setNumber("AnalyseMeshQuality", "CreateView", 1)
    before = set(gmsh.view.getTags())
    gmsh.plugin.run("AnalyseMeshQuality")
    worst = math.inf
    for view in set(gmsh.view.getTags()) - before:
        _, _, data, _, _ = gmsh.view.getModelData(view, 0)
        worst = min(worst, min(min(values) for values in data))
        gmsh.view.remove(view)
    return worst


def mesh_and_write(path: Path, dim: int, order: int) -> Path:
    """Mesh the current model in ``dim`` dimensions at geometric ``order`` and write ``path``.

    The file is written to a temporary name and renamed, so a concurrent reader never sees a
    half-written mesh.
    """
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order}")
    gmsh.model.mesh.generate(dim)
    if order == 2:
        gmsh.model.mesh.setOrder(2)
        # gmsh's high-order optimisation is not reproducible: on a coarse curved mesh (h = D/2)
        # it moves the mid-side nodes differently in each process and after each earlier mesh
        # (measured: five runs, five different files, and P2 cantilever tips 1 % apart). So it
        # runs only where it is needed, to untangle an element that curving inverted.
        if not min_scaled_jacobian(dim) > 0.0:
            untangle_second_order(dim)
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.option.setNumber("Mesh.SaveAll", 0)  # only elements that belong to a physical group
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.msh")
    gmsh.write(str(tmp))
    os.replace(tmp, path)
    return path


def untangle_second_order(dim: int) -> None:
    """gmsh's high-order optimisation (elastic analogy, then the scaled Jacobian), for a
    second-order mesh with an inverted element; raises ValueError if one stays inverted."""
    gmsh.option.setNumber("Mesh.HighOrderOptimize", 2)
    missed = ""
    try:
        gmsh.model.mesh.optimize("HighOrder")
    except Exception as error:  # noqa: BLE001 - gmsh raises a bare Exception
        missed = f" (gmsh: {error})"  # a missed quality target; fine if nothing is inverted
    finally:
        gmsh.option.setNumber("Mesh.HighOrderOptimize", 0)
    worst = min_scaled_jacobian(dim)
    if not worst > 0.0:
        raise ValueError(
            f"the second-order mesh has inverted elements (smallest scaled Jacobian "
            f"{worst:.3g}) after gmsh's high-order optimisation{missed}; choose a smaller "
            "mesh_size")


#: Bump when a generator's output changes for the same parameters, to invalidate caches.
#: 2: second-order meshes are optimised only when curving inverts an element.
GENERATOR_VERSION = 2


def parameter_hash(kind: str, params: dict) -> str:
    """Twelve hex digits identifying a generator and its parameters (floats via ``repr``)."""
    text = json.dumps({"kind": kind, "version": GENERATOR_VERSION, **params}, sort_keys=True,
                      default=repr)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def close(a: float, b: float, scale: float) -> bool:
    """Whether two coordinates coincide to the geometry tolerance relative to ``scale``."""
    return abs(a - b) <= GEOMETRY_RTOL * max(scale, 1.0)
