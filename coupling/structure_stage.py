"""The structure stage: the pier alone under the load its case prescribes.

``run_structure(cfg, out_dir)`` meshes the pier (cached by parameters), builds the
:class:`structure.model.ElasticModel`, applies ``[structure.load]``, runs the analyses of
``[structure] analysis`` and writes into ``out_dir``:

- ``structure.xdmf`` (+ ``.h5``): fields ``displacement`` (m), ``von_mises_stress`` (Pa),
  ``shear_stress`` (Pa, transverse shear on horizontal sections) and ``shear_traction`` (Pa,
  its vector); ``structure_modes.xdmf``: ``mode_shape`` with time = mode number;
- ``structure_top_displacement.csv`` (t, ux, uy, uz at the centre of the top face) and
  ``structure_base_reaction.csv`` (t, Fx, Fy, Fz, Mx, My, Mz about the base centre);
- ``structure_deflection.csv``/``.png`` (static centreline deflection against the beam
  reference) or ``structure_top_displacement.png`` (dynamic);
- ``structure_wetted_surface_facets.csv``: the ordered ``wetted_surface`` facets (index,
  centroid, normal, area) that a per-facet traction (``load.file = "*.npy"``) refers to; the
  coupling's facets are the whole lateral surface (:class:`LateralSurface`: these, then the
  ``dry_surface`` ones).

It returns the metrics dict for ``summary.json``. It is collective over ``comm``: run it on
every rank (``mpirun -n N``); files other than the XDMF are written by rank 0.

Run alone (before the CLI has a ``structure`` command)::

    python -m coupling.structure_stage cases/cantilever-uniform --out /tmp/out \
        --set structure.mesh_size=0.2
    mpirun -n 2 .venv/bin/python -m coupling.structure_stage cases/cantilever-uniform
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import pathlib
import time
import tomllib
from collections.abc import Callable

import numpy as np
from mpi4py import MPI

from coupling.output import provenance
from coupling.schema import ConfigError, build_section
from coupling.structure_config import StructureConfig
from meshes import cached_msh
from structure import analytic, loads

Log = Callable[[str], None]


# -- mesh --------------------------------------------------------------------------------------
def mesh_kind(cfg: StructureConfig) -> str:
    """The :data:`meshes.GENERATORS` entry of this configuration."""
    return "bar" if cfg.geometry == "bar" else "cylinder"


def mesh_parameters(cfg: StructureConfig) -> dict:
    """Parameters of the mesh generator (:func:`meshes.cylinder.cylinder_msh`, or
    :func:`meshes.box.bar_msh` for the bar, with its tip face wetted)."""
    if cfg.geometry == "bar":
        return {"length": cfg.length, "thickness": cfg.thickness, "mesh_size": cfg.mesh_size,
                "origin": (0.0, -0.5 * cfg.thickness, 0.0), "order": cfg.element_degree,
                "wet_tip": True}
    return {
        "diameter": cfg.diameter,
        "length": cfg.length,
        "mesh_size": cfg.mesh_size,
        "wall_thickness": cfg.wall_thickness,
        "still_water_level": cfg.still_water_level,
        "waterline_refinement": cfg.waterline_refinement,
        "waterline_band": cfg.waterline_band or cfg.diameter,
        "order": cfg.element_degree,
    }


def cached_mesh(cfg: StructureConfig, out_dir: pathlib.Path, comm: MPI.Comm,
                log: Log) -> pathlib.Path:
    """Generate (rank 0, once per parameter set) or reuse ``out_dir/mesh_cylinder_<hash>.msh``."""
    result = None
    if comm.rank == 0:
        try:
            result = cached_msh(out_dir, mesh_kind(cfg), **mesh_parameters(cfg))
        except Exception as error:  # noqa: BLE001 - re-raised on every rank below
            result = error
    result = comm.bcast(result, root=0)
    if isinstance(result, Exception):
        raise result
    path, generated = result
    if comm.rank == 0:
        log(f"structure: mesh {'generated' if generated else 'reused'}: {path.name}")
    return path


# -- loads -------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class BeamLoad:
    """The applied load seen as a beam load, for the Euler-Bernoulli/Timoshenko reference."""

    line_load: Callable[[np.ndarray], np.ndarray] | None = None
    tip_force: float = 0.0
    breakpoints: tuple[float, ...] = ()


def lateral_groups(model) -> list[str]:
    """The outer lateral surface: ``wetted_surface`` plus ``dry_surface`` when split."""
    return [g for g in ("wetted_surface", "dry_surface") if model.domain.has_group(g)]


class LateralSurface:
    """The outer lateral surface (:func:`lateral_groups`) as one ordered facet set: each
    group's facets in its global order, in turn. The fluid's load goes onto all of it, as
    the water reaches above its still level (the run-up on the front face, a wave's crest);
    mapped onto ``wetted_surface`` alone, that load would be pressed below the waterline with
    its resultant and moment kept. Measured on pier-current-oneway's mean load over 2.0-3.75 s
    (6 % of the in-line force above the still level): the tip 4.0 % under that of the
    particle forces applied where they act, against 0.6 % mapped onto the whole surface
    (tests/test_one_way.py). Geometry on rank ``root`` only (None elsewhere)."""

    def __init__(self, model, root: int = 0) -> None:
        self.model = model
        self.root = root
        self.groups = lateral_groups(model)
        sets = [model.facet_set(g) for g in self.groups]
        self._splits = np.cumsum([f.num_global for f in sets])[:-1]
        gathered = [f.gather(root) for f in sets]
        self.centroids = self.normals = self.areas = None
        if model.comm.rank == root:
            self.centroids = np.concatenate([f.centroids for f in gathered])
            self.normals = np.concatenate([f.normals for f in gathered])
            self.areas = np.concatenate([f.areas for f in gathered])

    def load_mapping(self, reference_points=None, reference_normals=None):
        """The conservative :class:`~coupling.mapping.LoadMapping` onto these facets, with the
        moment about the base centre (rank ``root`` only); fixed on the particles'
        ``reference_points`` where given."""
        from coupling.mapping import LoadMapping

        return LoadMapping(self.centroids, self.areas, moment_origin=self.model.base_centre,
                           normals=self.normals, reference_points=reference_points,
                           reference_normals=reference_normals)

    def load_vector(self, traction: np.ndarray | None):
        """Consistent nodal forces (PETSc vector) of a traction (Pa) per facet in this set's
        order, given on rank ``root`` (None elsewhere). Collective."""
        parts = (np.split(traction, self._splits) if self.model.comm.rank == self.root
                 else [None] * len(self.groups))
        vector = self.model.traction_load_global(self.groups[0], parts[0], self.root)
        for group, part in zip(self.groups[1:], parts[1:], strict=True):
            extra = self.model.traction_load_global(group, part, self.root)
            vector.axpy(1.0, extra)
            extra.destroy()
        return vector


def _line_load_vector(model, groups: list[str], profile, direction, length: float):
    """Load vector of a line load q(s) (N/m) spread around the perimeter of ``groups``."""
    area = sum(model.facet_set(g).total_area() for g in groups)
    total = model.zero_load()
    for group in groups:
        facets = model.facet_set(group)
        points = facets.quadrature_points.reshape(-1, 3)
        traction = loads.line_load_traction(points, profile, direction, area / length,
                                            model.base_centre, model.axis)
        total.axpy(1.0, model.traction_load(group, traction.reshape(facets.num_local, -1, 3)))
    return total


def build_load(model, cfg: StructureConfig, case_dir: pathlib.Path | None = None):
    """The load pattern F0 of ``[structure.load]`` (without self-weight) and its beam view.

    Returns
    -------
    (PETSc.Vec, BeamLoad | None)
        The nodal load vector and, where the load is a lateral line load on the pier, the
        equivalent beam load for the analytic reference (else ``None``).
    """
    spec = cfg.load
    direction = loads.unit(spec.direction)
    lateral = abs(float(direction @ model.axis)) < 1e-12
    length, wet = cfg.length, cfg.wetted_length
    wet_top = wet if 0.0 < wet < length else length  # top of the wetted_surface group
    beam = None
    if spec.type == "none":
        return model.zero_load(), None
    if spec.type == "uniform_line":
        q = spec.line_load
        vector = _line_load_vector(model, lateral_groups(model), lambda s: np.full_like(s, q),
                                   direction, length)
        beam = BeamLoad(line_load=lambda s: np.full_like(s, q))
    elif spec.type == "tip_force":
        top = model.facet_set("top")
        traction = np.tile(spec.force / top.total_area() * direction, (top.num_local, 1))
        vector = model.traction_load("top", traction)
        beam = BeamLoad(tip_force=spec.force)
    elif spec.type in ("half_surface_pressure", "hydrostatic"):
        facets = model.facet_set("wetted_surface")
        points = facets.quadrature_points.reshape(-1, 3)
        normals = facets.quadrature_normals.reshape(-1, 3)
        if spec.type == "half_surface_pressure":
            traction = loads.half_surface_pressure(points, normals, spec.pressure, direction)
            q = spec.pressure * cfg.diameter
            beam = BeamLoad(line_load=lambda s: np.where(s <= wet_top, q, 0.0),
                            breakpoints=(wet_top,))
        else:
            rho_g = cfg.water_density * spec.gravity_acceleration
            traction = loads.hydrostatic_pressure(points, normals, direction, cfg.water_density,
                                                  spec.gravity_acceleration, wet,
                                                  model.base_centre, model.axis)
            beam = BeamLoad(line_load=lambda s: rho_g * np.maximum(wet - s, 0.0) * cfg.diameter,
                            breakpoints=(wet,))
        vector = model.traction_load("wetted_surface", traction.reshape(facets.num_local, -1, 3))
    elif spec.type == "morison":
        def profile(s):
            return loads.morison_line_load(
                s, diameter=cfg.diameter, depth=wet, water_density=cfg.water_density,
                drag_coefficient=spec.drag_coefficient,
                inertia_coefficient=spec.inertia_coefficient,
                current_velocity=spec.current_velocity, wave_height=spec.wave_height,
                wave_period=spec.wave_period, phase=spec.wave_phase,
                gravity=spec.gravity_acceleration)
        vector = _line_load_vector(model, ["wetted_surface"], profile, direction, wet_top)
        beam = BeamLoad(line_load=profile, breakpoints=(wet,))
    elif spec.type == "file":
        path = pathlib.Path(spec.file)
        if not path.is_absolute():
            path = (case_dir or pathlib.Path.cwd()) / path
        if path.suffix == ".npy":
            traction = np.load(path) if model.comm.rank == 0 else None
            vector = model.traction_load_global("wetted_surface", traction)
        else:
            table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
            z, components = table[:, 0], table[:, 1:4]
            vector = model.zero_load()
            for c in range(3):
                e = np.eye(3)[c]

                def profile(s, c=c):
                    return np.interp(s, z, components[:, c], left=0.0, right=0.0)
                vector.axpy(1.0, _line_load_vector(model, lateral_groups(model), profile, e,
                                                   length))
            if np.allclose(np.cross(components, direction), 0.0):
                along = components @ direction
                beam = BeamLoad(line_load=lambda s: np.interp(s, z, along, left=0.0, right=0.0),
                                breakpoints=tuple(z))
    else:  # pragma: no cover - the schema rejects other types
        raise ConfigError(f"unknown load type {spec.type!r}")
    return vector, (beam if lateral else None)


# -- references ---------------------------------------------------------------------------------
def cantilever(cfg: StructureConfig) -> analytic.Cantilever:
    """The Timoshenko cantilever with this pier's section and material."""
    section = analytic.CircularSection.from_wall(cfg.diameter, cfg.wall_thickness)
    return analytic.Cantilever(cfg.E, cfg.nu, cfg.length, section)


def _frequency_reference(cfg: StructureConfig, added_mass: bool) -> tuple[float, str]:
    beam = cantilever(cfg)
    structural = cfg.rho * beam.section.area
    if not added_mass:
        return beam.frequency(structural), "Euler-Bernoulli (beta1 L)^2, dry"
    m_a = analytic.added_mass_per_length(cfg.water_density, cfg.added_mass_coefficient,
                                         cfg.diameter)
    wet = cfg.wetted_length
    if wet >= cfg.length:
        return beam.frequency(structural + m_a), "Euler-Bernoulli (beta1 L)^2, m + m_a"
    return (beam.frequency_two_mass(structural + m_a, structural, wet),
            "Euler-Bernoulli, exact two-segment solution (m + m_a below the waterline)")


# -- output helpers -------------------------------------------------------------------------------
#: the per-frame (one-way) or per-window (two-way) peak stresses of the pier
STRESS_SERIES_NAME = "structure_stress.csv"
STRESS_COLUMNS = ("t", "max_von_mises_Pa", "max_shear_stress_Pa")


#: the base reaction (force and moment about the base centre the pier pushes into its support)
REACTION_SERIES_NAME = "structure_base_reaction.csv"
REACTION_COLUMNS = ("t", "Fx", "Fy", "Fz", "Mx", "My", "Mz")


def peak_reactions(path: pathlib.Path, gdim: int) -> dict[str, float]:
    """:func:`reaction_peaks` of a reaction series (:data:`REACTION_SERIES_NAME`), over every
    row, so over every part of a resumed run (zeros for a series with no rows)."""
    data = _series(path)
    rows = (np.column_stack([data[c] for c in REACTION_COLUMNS[1:]]) if data.size
            else np.zeros((1, 6)))
    return reaction_peaks(rows, gdim)


def reaction_peaks(reactions: np.ndarray, gdim: int) -> dict[str, float]:
    """``base_reaction_max_N`` and ``base_moment_max_Nm`` of (n, 6) rows [F, M]: the largest
    base shear and bending moment. For the vertical pier (``gdim`` 3, axis z) they are the
    horizontal parts, |(Fx, Fy)| and |(Mx, My)|, leaving out the torsion Mz; for a 2D bar in
    the xy plane (``gdim`` 2) the shear is |(Fx, Fy)| and the bending moment is |Mz|, its only
    moment."""
    if gdim not in (2, 3):
        raise ValueError(f"gdim must be 2 or 3, got {gdim!r}")
    r = np.atleast_2d(reactions)
    bending = np.abs(r[:, 5]) if gdim == 2 else np.hypot(r[:, 3], r[:, 4])
    return {"base_reaction_max_N": float(np.max(np.hypot(r[:, 0], r[:, 1]))),
            "base_moment_max_Nm": float(np.max(bending))}


def _series(path: pathlib.Path) -> np.ndarray:
    """A CSV series as a structured array (empty when it holds only its header)."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    return np.atleast_1d(data) if data.dtype.names else np.empty(0)


def peak_stresses(path: pathlib.Path) -> dict[str, float]:
    """:func:`stress_peaks` of a stress series (:data:`STRESS_SERIES_NAME`), over every row, so
    over every part of a resumed run (zeros for a series with no rows)."""
    data = _series(path)
    rows = (np.column_stack([data[c] for c in STRESS_COLUMNS[1:]]) if data.size
            else np.zeros((1, 2)))
    return stress_peaks(rows)


def stress_peaks(stresses: np.ndarray) -> dict[str, float]:
    """``max_von_mises_Pa`` and ``max_shear_stress_Pa`` of (n, 2) rows [von Mises, shear]."""
    s = np.atleast_2d(stresses)
    return {"max_von_mises_Pa": float(s[:, 0].max()), "max_shear_stress_Pa": float(s[:, 1].max())}


def _write_csv(path: pathlib.Path, header: list[str], rows) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for row in rows:
            writer.writerow([f"{v:.12g}" for v in row])


def _plot(path: pathlib.Path, series: dict, xlabel: str, ylabel: str, title: str) -> None:
    """A PNG of ``{label: (x, y, matplotlib style)}``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for label, (x, y, style) in series.items():
        ax.plot(x, y, style, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _vec(values) -> list[float]:
    return [float(v) for v in np.asarray(values).ravel()]


def _relative_error(measured: np.ndarray, reference: np.ndarray) -> float:
    scale = float(np.linalg.norm(reference))
    return float(np.linalg.norm(np.asarray(measured) - reference) / scale) if scale else 0.0


# -- the stage ------------------------------------------------------------------------------------
def build_model(cfg: StructureConfig, out_dir: pathlib.Path, comm: MPI.Comm, log: Log):
    """Mesh (cached) and the :class:`~structure.model.ElasticModel` of ``cfg``, with the added
    mass of the wetted length. Returns (model, metrics, timings, rank-0 log)."""
    from structure.domain import read_domain
    from structure.model import ElasticModel, Material

    if cfg.model != "elastic":
        raise ConfigError(f"Key 'structure.model' has value {cfg.model!r}; the structure stage "
                          "solves only 'elastic' (rigid models need no FEM).")
    out_dir = pathlib.Path(out_dir)
    if comm.rank == 0:
        out_dir.mkdir(parents=True, exist_ok=True)
        log_rank0 = log
    else:
        def log_rank0(_message: str) -> None:
            return None
    comm.barrier()
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    mesh_path = cached_mesh(cfg, out_dir, comm, log_rank0)
    timings["mesh_s"] = time.perf_counter() - clock
    clock = time.perf_counter()
    domain = read_domain(mesh_path, comm)
    model = ElasticModel(
        domain, Material(cfg.E, cfg.nu, cfg.rho), cfg.element_degree,
        linear_solver=cfg.linear_solver, petsc_options=dict(cfg.petsc_options),
        fixed=cfg.fixed_groups, rayleigh_alpha=cfg.rayleigh_alpha,
        rayleigh_beta=cfg.rayleigh_beta, axis=cfg.axis)
    wet = cfg.wetted_length
    added_mass = wet > 0.0 and cfg.added_mass_coefficient > 0.0
    metrics: dict = {
        "structure_model": "elastic",
        "analysis": cfg.analysis,
        "mpi_ranks": comm.size,
        "element_degree": cfg.element_degree,
        "mesh_size_m": cfg.mesh_size,
        "mesh_file": mesh_path.name,
        "num_cells": model.num_cells,
        "num_dofs": model.num_dofs,
    }
    if added_mass:
        m_a = analytic.added_mass_per_length(cfg.water_density, cfg.added_mass_coefficient,
                                             cfg.diameter)
        area = model.facet_set("wetted_surface").total_area()
        # Per unit area of the *mesh* surface, so that the total added mass is exactly m_a L_w.
        model.set_added_mass(m_a * wet / area)
        metrics["added_mass_per_length_kg_m"] = m_a
        metrics["wetted_length_m"] = wet
    log_rank0(f"structure: {model.num_cells} cells, {model.num_dofs} dofs, P{cfg.element_degree}, "
              f"{comm.size} rank(s)")

    timings["model_s"] = time.perf_counter() - clock
    return model, metrics, timings, log_rank0


def run_structure(cfg: StructureConfig, out_dir: pathlib.Path, comm: MPI.Comm = MPI.COMM_WORLD,
                  log: Log = print, *, case_dir: pathlib.Path | None = None,
                  write_fields: bool = True) -> dict:
    """Mesh, solve and post-process the pier of ``cfg``; return the metrics.

    Parameters
    ----------
    cfg
        The ``[structure]`` section.
    out_dir
        Output folder (created); the mesh cache lives there too.
    comm
        Communicator over which the structure is distributed.
    log
        Called with progress lines on rank 0.
    case_dir
        Folder against which a relative ``load.file`` is resolved (default: the working
        directory).
    write_fields
        Write the XDMF fields (off for convergence sweeps).

    Returns
    -------
    dict
        JSON-ready metrics: ``tip_displacement_m`` [x, y, z] at the centre of the top face
        (for a hollow pile, whose centre holds no material, the mean of four mid-wall points),
        ``top_mean_displacement_m`` (mean over the top face, static),
        ``base_reaction_N`` and ``base_moment_Nm`` (what the pier transmits to its foundation,
        moment about the base centre), ``applied_force_N``, ``equilibrium_error_rel``,
        ``natural_frequencies_hz`` (modal), ``solver``, ``mpi_ranks``, sizes, timings and the
        analytic comparisons (``tip_deflection_analytic_m``, ``tip_deflection_error_rel``,
        ``frequency_analytic_hz``, ``frequency_error_rel``, ``dynamic_amplification``, ...).
    """
    out_dir = pathlib.Path(out_dir)
    model, metrics, timings, log_rank0 = build_model(cfg, out_dir, comm, log)
    clock = time.perf_counter()
    wet = cfg.wetted_length
    added_mass = wet > 0.0 and cfg.added_mass_coefficient > 0.0
    facets = model.facet_set("wetted_surface").gather()
    if comm.rank == 0:
        rows = np.column_stack([np.arange(len(facets.areas)), facets.centroids, facets.normals,
                                facets.areas])
        _write_csv(out_dir / "structure_wetted_surface_facets.csv",
                   ["index", "cx", "cy", "cz", "nx", "ny", "nz", "area"], rows)
    pattern, beam_load = build_load(model, cfg, case_dir)
    self_weight = model.gravity_load(cfg.load.gravity)
    timings["setup_s"] = time.perf_counter() - clock

    tip_probe = _tip_probe(model, cfg)
    direction = loads.unit(cfg.load.direction)
    beam = cantilever(cfg)
    writer = (model.writer(out_dir / "structure.xdmf")
              if write_fields and cfg.analysis != "modal" else None)
    metrics["shear_coefficient_cowper"] = beam.section.shear_coefficient(cfg.nu)

    try:
        if cfg.analysis in ("static", "static+modal"):
            _static(cfg, model, pattern, self_weight, tip_probe, beam, beam_load, direction,
                    writer, out_dir, metrics, timings, log_rank0)
        if cfg.analysis in ("modal", "static+modal"):
            _modal(cfg, model, added_mass, out_dir, write_fields, metrics, timings, log_rank0)
        if cfg.analysis == "dynamic":
            _dynamic(cfg, model, pattern, self_weight, tip_probe, direction, writer, out_dir,
                     metrics, timings, log_rank0)
    finally:
        if writer is not None:
            writer.close()
    metrics["solver"] = model.solver_info()
    if cfg.analysis in ("modal", "static+modal"):
        metrics["solver"]["eigensolver"] = metrics["modal_method"]
    timings.update(model.timings)
    metrics["timings_s"] = timings
    return metrics


def _axis_points(model, cfg: StructureConfig, heights: np.ndarray):
    """A function u -> (len(heights), 3) of the member's centreline displacement.

    Solid pier: u on the axis. Hollow pile (no material on the axis): the mean of u at four
    points of the mid-wall circle, which cancels the rotation of the section to second order.
    """
    base = model.base_centre + heights[:, None] * model.axis
    if cfg.wall_thickness <= 0.0:
        return model.point_locator(base)
    radius = 0.5 * cfg.diameter - 0.5 * cfg.wall_thickness
    offsets = radius * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], dtype=float)
    evaluate = model.point_locator((base[:, None, :] + offsets[None]).reshape(-1, 3))
    return lambda u: evaluate(u).reshape(len(heights), 4, 3).mean(axis=1)


def _tip_probe(model, cfg: StructureConfig):
    """u -> (1, 3) displacement of the centre of the top face (see :func:`_axis_points`)."""
    return _axis_points(model, cfg, np.array([cfg.length]))


def _static(cfg, model, pattern, self_weight, tip_probe, beam, beam_load, direction, writer,
            out_dir, metrics, timings, log) -> None:
    load = pattern.copy()
    load.axpy(1.0, self_weight)
    clock = time.perf_counter()
    u = model.solve_static(load)  # includes the factorisation (also timed as static_setup_s)
    timings["static_solve_s"] = time.perf_counter() - clock
    tip = tip_probe(u)[0]
    reaction, moment = model.base_reaction(load)
    applied, applied_moment = model.resultant(load)
    von_mises, shear, _ = model.stress_fields()
    metrics.update({
        "tip_displacement_m": _vec(tip),
        "base_reaction_N": _vec(reaction),
        "base_moment_Nm": _vec(moment),
        "applied_force_N": _vec(applied),
        "applied_moment_Nm": _vec(applied_moment),
        "equilibrium_error_rel": _relative_error(reaction, applied),
        "moment_equilibrium_error_rel": _relative_error(moment, applied_moment),
        "max_von_mises_Pa": model.max_abs(von_mises),
        "max_shear_stress_Pa": model.max_abs(shear),
    })
    if writer is not None:
        writer.write(0.0)
    # Centreline deflection along the load direction, against the beam reference.
    heights = np.linspace(0.0, cfg.length, 41)
    deflection = _axis_points(model, cfg, heights)(u) @ direction
    top = model.facet_set("top")
    metrics["top_mean_displacement_m"] = _vec(top.integral(u) / top.total_area())
    reference = None
    if beam_load is not None and not np.any(cfg.load.gravity):
        reference = beam.deflection(heights, beam_load.line_load, beam_load.tip_force,
                                    beam_load.breakpoints)
        tip_reference = float(reference[-1])
        tip_fe = float(tip @ direction)
        if cfg.load.type == "uniform_line":
            parts = beam.tip_deflection_uniform(cfg.load.line_load)
        elif cfg.load.type == "tip_force":
            parts = beam.tip_deflection_point(cfg.load.force)
        else:
            parts = None
        metrics.update({
            "tip_deflection_fe_m": tip_fe,
            "tip_deflection_analytic_m": tip_reference,
            "tip_deflection_error_rel": (tip_fe - tip_reference) / tip_reference,
            "tip_deflection_reference": "Euler-Bernoulli + Timoshenko shear (Cowper kappa)",
        })
        if parts is not None:
            metrics["tip_deflection_bending_m"], metrics["tip_deflection_shear_m"] = parts
    if model.comm.rank == 0:
        _write_csv(out_dir / "structure_top_displacement.csv", ["t", "ux", "uy", "uz"],
                   [[0.0, *tip]])
        _write_csv(out_dir / "structure_base_reaction.csv",
                   ["t", "Fx", "Fy", "Fz", "Mx", "My", "Mz"], [[0.0, *reaction, *moment]])
        columns = [heights, deflection] + ([reference] if reference is not None else [])
        _write_csv(out_dir / "structure_deflection.csv",
                   ["z", "deflection_fe"] + (["deflection_beam"] if reference is not None else []),
                   np.column_stack(columns))
        series = {"FEM centreline": (deflection, heights, "o")}
        if reference is not None:
            series["Timoshenko beam"] = (reference, heights, "-")
        _plot(out_dir / "structure_deflection.png", series, "deflection along load [m]",
              "z [m]", f"Static deflection ({cfg.load.type}, P{cfg.element_degree})")
    log(f"structure: static tip displacement {tip.tolist()} m, base reaction "
        f"{reaction.tolist()} N")


def _modal(cfg, model, added_mass, out_dir, write_fields, metrics, timings, log) -> None:
    clock = time.perf_counter()
    result = model.modal(cfg.num_modes)
    timings["modal_s"] = time.perf_counter() - clock
    reference, label = _frequency_reference(cfg, added_mass)
    first = result.frequencies_hz[0]
    metrics.update({
        "natural_frequencies_hz": result.frequencies_hz,
        "modal_method": result.method,
        "frequency_analytic_hz": reference,
        "frequency_reference": label,
        "frequency_error_rel": (first - reference) / reference,
    })
    if write_fields:
        with model.writer(out_dir / "structure_modes.xdmf") as modes:
            for number, mode in enumerate(result.modes, start=1):
                modes.write_function(mode, float(number))
    log(f"structure: natural frequencies {np.round(result.frequencies_hz, 4).tolist()} Hz "
        f"(reference first bending {reference:.4f} Hz, {label})")


def _dynamic(cfg, model, pattern, self_weight, tip_probe, direction, writer, out_dir, metrics,
             timings, log) -> None:
    spec = cfg.load

    def load_at(t: float):
        vector = pattern.copy()
        vector.scale(loads.time_factor(spec.time_function, t, spec.ramp_time, spec.frequency))
        vector.axpy(1.0, self_weight)
        return vector

    static_tip = None
    if spec.time_function in ("step", "ramp"):
        final = load_at(cfg.end_time + spec.ramp_time)
        static_tip = tip_probe(model.solve_static(final))[0]
        final.destroy()
    clock = time.perf_counter()
    solver = model.dynamic(cfg.dt, cfg.time_integrator, cfg.rho_infinity)
    load = load_at(0.0)
    solver.initialize(load)
    timings["dynamic_setup_s"] = time.perf_counter() - clock
    steps = int(round(cfg.end_time / cfg.dt))
    times, tips, reactions = [0.0], [tip_probe(solver.u)[0]], []
    force, moment = solver.base_reaction()
    reactions.append([*force, *moment])
    if writer is not None:
        writer.write(0.0)
    clock = time.perf_counter()
    for n in range(1, steps + 1):
        load.destroy()
        load = load_at(n * cfg.dt)
        solver.step(load)
        times.append(solver.t)
        tips.append(tip_probe(solver.u)[0])
        force, moment = solver.base_reaction()
        reactions.append([*force, *moment])
        if writer is not None and n % cfg.output_every == 0:
            writer.write(solver.t)
    timings["dynamic_steps_s"] = time.perf_counter() - clock
    times, tips, reactions = np.array(times), np.array(tips), np.array(reactions)
    along = tips @ direction
    peak = int(np.argmax(np.abs(along)))
    metrics.update({
        "tip_displacement_m": _vec(tips[-1]),
        "base_reaction_N": _vec(reactions[-1, :3]),
        "base_moment_Nm": _vec(reactions[-1, 3:]),
        "time_steps": steps,
        "time_integrator": cfg.time_integrator,
        "peak_tip_deflection_m": float(along[peak]),
        "peak_time_s": float(times[peak]),
        "response_frequency_hz": _crossing_frequency(times, along),
    })
    if static_tip is not None:
        static_along = float(static_tip @ direction)
        metrics["static_tip_deflection_m"] = static_along
        if static_along != 0.0:
            metrics["dynamic_amplification"] = float(along[peak]) / static_along
    if model.comm.rank == 0:
        _write_csv(out_dir / "structure_top_displacement.csv", ["t", "ux", "uy", "uz"],
                   np.column_stack([times, tips]))
        _write_csv(out_dir / "structure_base_reaction.csv",
                   ["t", "Fx", "Fy", "Fz", "Mx", "My", "Mz"], np.column_stack([times, reactions]))
        series = {"FEM top centre": (times, along, "-")}
        if static_tip is not None:
            series["static"] = (times, np.full_like(times, float(static_tip @ direction)), "--")
        _plot(out_dir / "structure_top_displacement.png", series, "t [s]",
              "tip deflection along load [m]", f"Dynamic response ({cfg.time_integrator})")
    log(f"structure: {steps} steps of {cfg.dt} s, peak tip deflection {along[peak]:.6g} m at "
        f"t = {times[peak]:.4g} s")


def _crossing_frequency(times: np.ndarray, signal: np.ndarray) -> float | None:
    """Frequency (Hz) from the upward crossings of the signal's mean, or None if < 2."""
    centred = signal - 0.5 * (signal.max() + signal.min())
    up = np.flatnonzero((centred[:-1] < 0.0) & (centred[1:] >= 0.0))
    if len(up) < 2:
        return None
    # Linear interpolation of each crossing time.
    t = times[up] - centred[up] * (times[up + 1] - times[up]) / (centred[up + 1] - centred[up])
    return float((len(t) - 1) / (t[-1] - t[0]))


# -- mesh convergence ------------------------------------------------------------------------------
def mesh_convergence(cfg: StructureConfig, out_dir: pathlib.Path,
                     mesh_sizes: dict[int, tuple[float, ...]],
                     comm: MPI.Comm = MPI.COMM_WORLD, log: Log = print) -> dict:
    """Static tip deflection against the beam reference for each element degree and size.

    Parameters
    ----------
    mesh_sizes
        ``{degree: (h1, h2, ...)}``, e.g. ``{1: (0.125, 0.0625), 2: (0.25, 0.125, 0.1)}``.

    Writes ``out_dir/mesh_convergence.json`` and ``mesh_convergence.md`` (rank 0) and returns
    the JSON content: ``{"load", "diameter_m", "length_m", "reference", "rows": [{degree,
    mesh_size_m, num_cells, num_dofs, tip_deflection_fe_m, tip_deflection_analytic_m,
    tip_deflection_error_rel, solve_s}], "provenance"}``; ``solve_s`` includes the
    factorisation, and ``provenance`` is :func:`coupling.output.provenance` (the commit).
    """
    out_dir = pathlib.Path(out_dir)
    rows = []
    for degree, sizes in sorted(mesh_sizes.items()):
        for size in sizes:
            run = dataclasses.replace(cfg, mesh_size=size, element_degree=degree,
                                      analysis="static")
            metrics = run_structure(run, out_dir, comm, log, write_fields=False)
            rows.append({
                "degree": degree,
                "mesh_size_m": size,
                "num_cells": metrics["num_cells"],
                "num_dofs": metrics["num_dofs"],
                "tip_deflection_fe_m": metrics.get("tip_deflection_fe_m"),
                "tip_deflection_analytic_m": metrics.get("tip_deflection_analytic_m"),
                "tip_deflection_error_rel": metrics.get("tip_deflection_error_rel"),
                "solve_s": metrics["timings_s"]["static_solve_s"],
            })
    result = {"load": cfg.load.type, "diameter_m": cfg.diameter, "length_m": cfg.length,
              "reference": "Euler-Bernoulli + Timoshenko shear (Cowper kappa)", "rows": rows,
              "provenance": provenance(threads=1)}
    if comm.rank == 0:
        (out_dir / "mesh_convergence.json").write_text(json.dumps(result, indent=2))
        lines = [f"Cantilever {cfg.load.type}, D = {cfg.diameter} m, L = {cfg.length} m: tip "
                 "deflection against Euler-Bernoulli + Timoshenko (Cowper kappa)", "",
                 "| element | h [m] | cells | dofs | tip FE [m] | tip beam [m] | error |",
                 "|---|---|---|---|---|---|---|"]
        for r in rows:
            lines.append(f"| P{r['degree']} | {r['mesh_size_m']:g} | {r['num_cells']} | "
                         f"{r['num_dofs']} | {r['tip_deflection_fe_m']:.6e} | "
                         f"{r['tip_deflection_analytic_m']:.6e} | "
                         f"{100 * r['tip_deflection_error_rel']:+.3f} % |")
        (out_dir / "mesh_convergence.md").write_text("\n".join(lines) + "\n")
    return result


# -- standalone driver --------------------------------------------------------------------------
def load_structure_config(case_toml: pathlib.Path, overrides: list[str] = ()) -> StructureConfig:
    """``[structure]`` of a case file with ``section.key=value`` overrides (TOML values)."""
    with open(case_toml, "rb") as handle:
        document = tomllib.load(handle)
    for item in overrides:
        key, _, text = item.partition("=")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        table = document
        *parents, leaf = key.strip().split(".")
        for part in parents:
            table = table.setdefault(part, {})
        table[leaf] = value
    return build_section(StructureConfig, document.get("structure"), "structure")


def main(argv: list[str] | None = None) -> int:
    """``python -m coupling.structure_stage CASE_DIR [--out DIR] [--set k=v ...] [--no-fields]``.

    Writes ``OUT/structure_metrics.json`` (the metrics) besides the stage's outputs.
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("case_dir", type=pathlib.Path)
    parser.add_argument("--out", type=pathlib.Path, default=None)
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--no-fields", action="store_true", help="skip the XDMF fields")
    args = parser.parse_args(argv)
    cfg = load_structure_config(args.case_dir / "case.toml", args.overrides)
    out_dir = args.out or args.case_dir / "output"
    comm = MPI.COMM_WORLD
    try:
        metrics = run_structure(cfg, out_dir, comm, case_dir=args.case_dir,
                                write_fields=not args.no_fields)
    except Exception:
        if comm.size > 1:  # one failing rank must not leave the others in a collective
            import traceback

            traceback.print_exc()
            comm.Abort(1)
        raise
    if comm.rank == 0:
        (out_dir / "structure_metrics.json").write_text(json.dumps(metrics, indent=2))
        print(json.dumps(metrics, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
