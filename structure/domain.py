"""Mesh loading by named physical group, and ordered facet sets for surface loads.

This module, :mod:`structure.model` and :mod:`structure.flow_reference` are the only ones that
touch dolfinx (0.5.2 API).

A :class:`Domain` is a distributed dolfinx mesh with its cell and facet tags and the gmsh
physical-group *names*; boundaries are always looked up by name. A :class:`FacetSet` is one
named boundary group with, for every locally owned facet, its quadrature points, outward
normals, physical weights, the displacement basis at those points and the cell dofs. It turns a
traction given per facet, or per facet quadrature point, into consistent nodal forces, and it
gives every facet a position in a global order that does not depend on the number of ranks
(facets sorted by the input indices of their nodes). The coupling maps fluid loads onto that
order: ``gather()`` hands it the centroids, normals and areas, ``distribute()`` hands each
rank its share of a global array.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import basix
import gmsh
import numpy as np
from dolfinx import cpp, fem
from dolfinx.io import gmshio
from dolfinx.mesh import Mesh, MeshTagsMetaClass
from mpi4py import MPI


@dataclass
class Domain:
    """A distributed mesh with its tags and the gmsh physical-group names.

    Attributes
    ----------
    groups : dict[str, tuple[int, int]]
        ``name -> (dim, tag)`` for every physical group of the ``.msh``.
    """

    mesh: Mesh
    cell_tags: MeshTagsMetaClass
    facet_tags: MeshTagsMetaClass
    groups: dict[str, tuple[int, int]]
    path: Path | None = None

    @property
    def comm(self) -> MPI.Comm:
        return self.mesh.comm

    @property
    def gdim(self) -> int:
        return self.mesh.geometry.dim

    @property
    def geometry_degree(self) -> int:
        return self.mesh.geometry.cmap.degree

    @property
    def num_cells(self) -> int:
        """Number of cells over all ranks."""
        return self.mesh.topology.index_map(self.mesh.topology.dim).size_global

    def tag(self, name: str) -> int:
        """Tag of the facet group ``name``; KeyError naming the groups the mesh has."""
        fdim = self.mesh.topology.dim - 1
        if name not in self.groups or self.groups[name][0] != fdim:
            have = [n for n, (d, _) in self.groups.items() if d == fdim]
            raise KeyError(f"the mesh has no facet group {name!r}; it has {have}")
        return self.groups[name][1]

    def has_group(self, name: str) -> bool:
        return name in self.groups

    def facets(self, name: str) -> np.ndarray:
        """Local indices (owned and ghost) of the facets in group ``name``."""
        return self.facet_tags.find(self.tag(name))


def read_domain(path: str | Path, comm: MPI.Comm = MPI.COMM_WORLD, root: int = 0) -> Domain:
    """Read a gmsh ``.msh`` on rank ``root`` and distribute it over ``comm``.

    The geometric dimension is that of the gmsh model (2 or 3); the cells are the highest
    dimensional physical group and the facet tags are the physical groups one dimension down.
    Second-order (curved) elements are kept.
    """
    groups, gdim = None, None
    if comm.rank == root:
        gmsh.initialize(readConfigFiles=False)
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(str(path))
        groups = {gmsh.model.getPhysicalName(d, t): (d, t)
                  for d, t in gmsh.model.getPhysicalGroups()}
        gdim = gmsh.model.getDimension()
    groups, gdim = comm.bcast((groups, gdim), root=root)
    try:
        mesh, cell_tags, facet_tags = gmshio.model_to_mesh(gmsh.model, comm, root, gdim=gdim)
    finally:
        if comm.rank == root:
            gmsh.finalize()
    tdim = mesh.topology.dim
    mesh.topology.create_connectivity(tdim - 1, tdim)
    mesh.topology.create_connectivity(tdim, tdim - 1)
    return Domain(mesh, cell_tags, facet_tags, groups, Path(path))


@dataclass(frozen=True)
class FacetGeometry:
    """Global, ordered geometry of a facet group (what the coupling maps loads onto).

    Attributes
    ----------
    centroids, normals : ndarray (M, 3)
        Area-weighted centroid and mean outward unit normal of each facet.
    areas : ndarray (M,)
        Facet areas (m^2; lengths in m for 2D meshes).
    quadrature_points, quadrature_normals : ndarray (M, nq, 3)
        Physical quadrature points and the outward unit normal there.
    quadrature_weights : ndarray (M, nq)
        Physical weights (they sum to the facet area).
    """

    centroids: np.ndarray
    normals: np.ndarray
    areas: np.ndarray
    quadrature_points: np.ndarray
    quadrature_normals: np.ndarray
    quadrature_weights: np.ndarray


class FacetSet:
    r"""The locally owned facets of one named group, ready for load assembly.

    Parameters
    ----------
    domain
        The mesh and its named groups.
    name
        Facet group (for example ``"wetted_surface"``).
    space
        The vector displacement space (P1 or P2 Lagrange).
    quadrature_degree
        Degree of the facet quadrature rule; by default 2k + 1 for displacement degree k.

    Notes
    -----
    For facet f with quadrature points x_q, weights w_q (|J| included) and traction t_q, the
    consistent nodal force on dof i is

    .. math:: f_i = \sum_q w_q\, \phi_i(x_q)\, \mathbf t_q ,

    which for a constant traction equals ``assemble(inner(t, v) * ds(group))``.
    Geometry and basis are tabulated with basix on the reference cell, so curved (second
    order) facets are integrated on their true shape.
    """

    def __init__(self, domain: Domain, name: str, space: fem.FunctionSpace,
                 quadrature_degree: int | None = None):
        mesh = domain.mesh
        tdim, gdim = mesh.topology.dim, mesh.geometry.dim
        fdim = tdim - 1
        self.name = name
        self.comm = domain.comm
        self.gdim = gdim
        degree = space.ufl_element().degree()
        if quadrature_degree is None:
            quadrature_degree = 2 * degree + 1

        facets = domain.facets(name)
        facets = facets[facets < mesh.topology.index_map(fdim).size_local]
        f_to_c = mesh.topology.connectivity(fdim, tdim)
        cells = f_to_c.array[f_to_c.offsets[facets]]
        c_to_f = mesh.topology.connectivity(tdim, fdim)
        facets_per_cell = c_to_f.offsets[1] - c_to_f.offsets[0]
        cell_facets = c_to_f.array.reshape(-1, facets_per_cell)[cells]
        local_facet = np.argmax(cell_facets == facets[:, None], axis=1)

        cell_type = getattr(basix.CellType, mesh.topology.cell_type.name)
        facet_type = {basix.CellType.tetrahedron: basix.CellType.triangle,
                      basix.CellType.triangle: basix.CellType.interval}[cell_type]
        ref_points, ref_weights = basix.make_quadrature(
            basix.QuadratureType.Default, facet_type, quadrature_degree)
        ref_vertices = basix.geometry(cell_type)
        ref_facets = basix.topology(cell_type)[fdim]
        ref_normals = basix.cell.facet_outward_normals(cell_type)
        coord_element = basix.create_element(basix.ElementFamily.P, cell_type,
                                             mesh.geometry.cmap.degree,
                                             basix.LagrangeVariant.equispaced)
        # For k <= 2 all Lagrange variants coincide, so this basis is the one dolfinx uses.
        disp_element = basix.create_element(basix.ElementFamily.P, cell_type, degree,
                                            basix.LagrangeVariant.equispaced)

        nq = len(ref_weights)
        n_local = len(facets)
        self.num_quadrature_points = nq
        x = mesh.geometry.x[:, :gdim]
        geometry_dofs = mesh.geometry.dofmap.array.reshape(len(mesh.geometry.dofmap), -1)
        dofs_per_cell = space.dofmap.cell_dofs(0).size
        cell_dofs = space.dofmap.list.array.reshape(-1, dofs_per_cell)

        points = np.zeros((n_local, nq, 3))
        normals = np.zeros((n_local, nq, 3))
        weights = np.zeros((n_local, nq))
        basis = np.zeros((n_local, nq, disp_element.dim))
        for lf, vertices in enumerate(ref_facets):
            on = np.flatnonzero(local_facet == lf)
            if on.size == 0:
                continue
            v = ref_vertices[vertices]
            jac_facet = (v[1:] - v[0]).T  # (tdim, fdim)
            xi = v[0] + ref_points @ jac_facet.T
            geom_tab = coord_element.tabulate(1, xi)[:, :, :, 0]  # (1 + tdim, nq, ngeom)
            basis[on] = disp_element.tabulate(0, xi)[0, :, :, 0]
            node_x = x[geometry_dofs[cells[on]]]  # (n, ngeom, gdim)
            points[on, :, :gdim] = np.einsum("qk,nkg->nqg", geom_tab[0], node_x)
            jac = np.einsum("dqk,nkg->nqgd", geom_tab[1:], node_x)  # (n, nq, gdim, tdim)
            tangents = jac @ jac_facet  # (n, nq, gdim, fdim)
            if gdim == 3:
                raw = np.cross(tangents[..., 0], tangents[..., 1])
            else:
                raw = np.stack([tangents[..., 1, 0], -tangents[..., 0, 0]], axis=-1)
            measure = np.linalg.norm(raw, axis=-1)
            rhs = np.broadcast_to(ref_normals[lf][:, None], jac.shape[:-2] + (tdim, 1))
            outward = np.linalg.solve(np.swapaxes(jac, -1, -2), rhs)[..., 0]  # J^-T n_ref
            sign = np.sign(np.einsum("nqg,nqg->nq", raw, outward))
            normals[on, :, :gdim] = sign[..., None] * raw / measure[..., None]
            weights[on] = measure * ref_weights

        self.cells = cells
        self.local_facets = local_facet
        self.quadrature_points = points
        self.quadrature_normals = normals
        self.quadrature_weights = weights
        self._basis = basis
        self._block_dofs = cell_dofs[cells]
        self._bs = space.dofmap.index_map_bs

        self.areas = weights.sum(axis=1)
        self.centroids = np.einsum("nq,nqg->ng", weights, points) / self.areas[:, None]
        mean_normal = np.einsum("nq,nqg->ng", weights, normals)
        self.normals = mean_normal / np.linalg.norm(mean_normal, axis=1)[:, None]

        # Global order: facets sorted by the (sorted) input indices of their geometry nodes.
        nodes = cpp.mesh.entities_to_geometry(mesh._mesh, fdim, facets.astype(np.int32), False)
        keys = np.sort(np.asarray(mesh.geometry.input_global_indices, dtype=np.int64)[nodes],
                       axis=1)
        all_keys = self.comm.allgather(keys)
        counts = [len(k) for k in all_keys]
        stacked = np.concatenate(all_keys) if sum(counts) else keys
        order = np.lexsort(stacked.T[::-1])
        position = np.empty_like(order)
        position[order] = np.arange(len(order))
        start = sum(counts[: self.comm.rank])
        self.global_index = position[start:start + n_local]
        self.num_global = int(sum(counts))

    # -- sizes and totals --------------------------------------------------------------------
    @property
    def num_local(self) -> int:
        return len(self.cells)

    def total_area(self) -> float:
        """Area of the whole group (all ranks), m^2."""
        return self.comm.allreduce(float(self.areas.sum()), op=MPI.SUM)

    def mean_point(self) -> np.ndarray:
        """Area-weighted centroid of the whole group (all ranks)."""
        local = np.einsum("n,ng->g", self.areas, self.centroids)
        return self.comm.allreduce(local, op=MPI.SUM) / self.total_area()

    def mean_normal(self) -> np.ndarray:
        """Unit vector along the area-weighted mean outward normal of the whole group."""
        local = np.einsum("nq,nqg->g", self.quadrature_weights, self.quadrature_normals)
        total = self.comm.allreduce(local, op=MPI.SUM)
        return total / np.linalg.norm(total)

    # -- global order ----------------------------------------------------------------------------
    def gather(self, root: int = 0) -> FacetGeometry | None:
        """The group's geometry in global order on rank ``root`` (``None`` on the others)."""
        local = (self.global_index, self.centroids, self.normals, self.areas,
                 self.quadrature_points, self.quadrature_normals, self.quadrature_weights)
        parts = self.comm.gather(local, root=root)
        if self.comm.rank != root:
            return None
        order = np.concatenate([p[0] for p in parts])
        arrays = []
        for i in range(1, len(local)):
            stacked = np.concatenate([p[i] for p in parts])
            out = np.empty_like(stacked)
            out[order] = stacked
            arrays.append(out)
        return FacetGeometry(*arrays)

    def distribute(self, values: np.ndarray | None, root: int = 0) -> np.ndarray:
        """This rank's rows of an array given in global facet order on rank ``root``."""
        values = self.comm.bcast(values if self.comm.rank == root else None, root=root)
        values = np.asarray(values)
        if values.shape[0] != self.num_global:
            raise ValueError(f"expected {self.num_global} rows (facets of {self.name!r}), "
                             f"got {values.shape[0]}")
        return values[self.global_index]

    def integral(self, function) -> np.ndarray:
        """Integral of a function of the displacement space over the group (all ranks)."""
        bs = self._bs
        values = function.x.array.reshape(-1, bs)[self._block_dofs]  # (n, dofs, bs)
        at_points = np.einsum("nqi,nic->nqc", self._basis, values)
        local = np.einsum("nq,nqc->c", self.quadrature_weights, at_points)
        return self.comm.allreduce(local, op=MPI.SUM)

    # -- assembly ----------------------------------------------------------------------------
    def nodal_forces(self, traction: np.ndarray, size: int) -> np.ndarray:
        """Consistent nodal forces (local dof array of length ``size``) from local tractions.

        Parameters
        ----------
        traction
            Pa, either per facet ``(num_local, 3)`` (constant on each facet) or per quadrature
            point ``(num_local, nq, 3)``, in the order of :attr:`quadrature_points`. In 2D
            only the first two components are used.
        size
            Length of the local (owned + ghost) dof array to accumulate into.
        """
        traction = np.asarray(traction, dtype=float)
        if traction.ndim == 2:
            traction = np.broadcast_to(traction[:, None, :],
                                       (traction.shape[0], self.num_quadrature_points, 3))
        if traction.shape[:2] != (self.num_local, self.num_quadrature_points):
            raise ValueError(f"traction has shape {traction.shape}; expected "
                             f"({self.num_local}, 3) or ({self.num_local}, "
                             f"{self.num_quadrature_points}, 3)")
        bs = self._bs
        values = np.einsum("nq,nqi,nqc->nic", self.quadrature_weights, self._basis,
                           traction[..., :bs])
        index = self._block_dofs[:, :, None] * bs + np.arange(bs)
        return np.bincount(index.ravel(), weights=values.ravel(), minlength=size)
