"""One-way coupling: the structure under the fluid's stored interface history.

The fluid run writes ``interface.h5`` (one :class:`~coupling.interface.InterfaceLoad` per
``coupling.interval``, each the mean load over its interval). This stage maps every frame onto
the pier's whole lateral surface (:class:`~coupling.structure_stage.LateralSurface`, with
:class:`~coupling.mapping.LoadMapping`: conservative) and solves
the pier:

- ``structure.analysis = "static"`` (or ``"static+modal"``): quasi-static, K u = F(t_k) at
  every stored time (one factorisation, one back-substitution per frame);
- ``"dynamic"``: Newmark / generalised-α over the whole history with ``structure.dt``, the
  facet tractions linear in time between frames.

Outputs, beside the fluid's: ``structure.xdmf`` (displacement and stresses every
``structure.output_every`` frames or steps), ``structure_top_displacement.csv``,
``structure_base_reaction.csv``, ``structure_stress.csv`` (t, peak von Mises and shear stress),
``interface_mapping.csv`` (the fluid-side and mapped totals at each frame) and their plots. It
is collective over ``comm`` (the mapping runs on rank 0), so it can run under ``mpirun``.
"""

from __future__ import annotations

import pathlib
import time

import numpy as np
from mpi4py import MPI

from coupling.config import CaseConfig
from coupling.force_analysis import analysis_window
from coupling.interface import InterfaceHistory
from coupling.mapping import relative_mismatch
from coupling.recorder import INTERFACE_NAME
from coupling.structure_stage import (
    REACTION_COLUMNS,
    REACTION_SERIES_NAME,
    STRESS_COLUMNS,
    STRESS_SERIES_NAME,
    LateralSurface,
    Log,
    _plot,
    _tip_probe,
    _vec,
    _write_csv,
    build_model,
    reaction_peaks,
    stress_peaks,
)


def _horizontal(vectors: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.asarray(vectors)[:, :2], axis=1)


def structure_from_history(case: CaseConfig, out_dir: pathlib.Path,
                           comm: MPI.Comm = MPI.COMM_WORLD, log: Log = print,
                           history: pathlib.Path | None = None) -> dict:
    """Solve the pier of ``case`` under ``out_dir/interface.h5`` (or ``history``).

    Returns ``{"structure": {...}, "coupling": {...}}`` for ``summary.json`` ``metrics``.
    """
    cfg = case.structure
    out_dir = pathlib.Path(out_dir)
    frames = None
    history = pathlib.Path(history) if history is not None else out_dir / INTERFACE_NAME
    if comm.rank == 0:
        frames = InterfaceHistory(history).read()
        if len(frames) < 1:
            raise ValueError(f"{history} holds no frames")
    times = comm.bcast([f.t for f in frames] if frames is not None else None, root=0)
    model, metrics, timings, log0 = build_model(cfg, out_dir, comm, log)
    clock = time.perf_counter()
    surface = LateralSurface(model)
    tractions, sources = [], []
    if comm.rank == 0:
        mapping = surface.load_mapping()
        for frame in frames:
            mapped = mapping.map(frame)
            tractions.append(mapped.traction)
            sources.append(mapped)
    mapping_s = time.perf_counter() - clock
    self_weight = model.gravity_load(cfg.load.gravity)
    tip_probe = _tip_probe(model, cfg)

    def load_vector(traction):
        vector = surface.load_vector(traction)
        vector.axpy(1.0, self_weight)
        return vector

    # The conservation check on what the FEM actually receives (the assembled load vector).
    force_mismatch, moment_mismatch, totals = [], [], []
    for k in range(len(times)):
        vector = surface.load_vector(tractions[k] if comm.rank == 0 else None)
        force, moment = model.resultant(vector)
        vector.destroy()
        if comm.rank == 0:
            src = sources[k]
            force_mismatch.append(relative_mismatch(force, src.force_source, src.force_scale))
            moment_mismatch.append(relative_mismatch(moment, src.moment_source,
                                                     src.moment_scale))
            totals.append([times[k], *src.force_source, *src.moment_source, *force, *moment])

    writer = model.writer(out_dir / "structure.xdmf")
    series_t, tips, reactions, stresses = [], [], [], []

    def record(t, reaction):
        von_mises, shear, _ = model.stress_fields()
        series_t.append(t)
        tips.append(tip_probe(model.u)[0])
        reactions.append([*reaction[0], *reaction[1]])
        stresses.append([model.max_abs(von_mises), model.max_abs(shear)])

    clock = time.perf_counter()
    analysis = "quasi-static" if cfg.analysis in ("static", "static+modal") else "dynamic"
    try:
        if analysis == "quasi-static":
            for k, t in enumerate(times):
                vector = load_vector(tractions[k] if comm.rank == 0 else None)
                model.solve_static(vector)
                record(t, model.base_reaction(vector))
                vector.destroy()
                if k % cfg.output_every == 0 or k == len(times) - 1:
                    writer.write(t)
        else:
            _dynamic_history(cfg, model, times, tractions, load_vector, record, writer, comm)
    finally:
        writer.close()
    structure_s = time.perf_counter() - clock
    if cfg.analysis == "static+modal":
        result = model.modal(cfg.num_modes)
        metrics["natural_frequencies_hz"] = result.frequencies_hz

    tips, reactions, stresses = np.array(tips), np.array(reactions), np.array(stresses)
    horizontal = _horizontal(tips)
    series = np.asarray(series_t, dtype=float)
    try:
        t0, t1 = analysis_window(series, list(case.metrics.analysis_window) or None)
    except ValueError:  # too few frames in the window: report over all of them
        t0, t1 = float(series[0]), float(series[-1])
    inside = (series >= t0) & (series <= t1)
    metrics.update({
        "analysis": analysis,
        "frames": len(times),
        "tip_displacement_window_mean_m": _vec(tips[inside].mean(axis=0)),
        "tip_displacement_window_std_m": _vec(tips[inside].std(axis=0)),
        "analysis_window_s": [float(t0), float(t1)],
        "tip_displacement_max_m": float(horizontal.max()),
        "tip_displacement_rms_m": float(np.sqrt(np.mean(horizontal**2))),
        "tip_displacement_mean_m": _vec(tips.mean(axis=0)),
        "tip_displacement_std_m": _vec(tips.std(axis=0)),
        **stress_peaks(stresses),
        **reaction_peaks(reactions, model.gdim),
        "solver": model.solver_info(),
    })
    timings.update(model.timings)
    metrics["timings_s"] = timings
    coupling = {
        "mode": "one-way",
        "window_s": case.coupling_interval,
        "iterations_mean": 1.0,
        "frames": len(times),
        "max_force_mismatch_rel": float(max(force_mismatch)) if comm.rank == 0 else None,
        "max_moment_mismatch_rel": float(max(moment_mismatch)) if comm.rank == 0 else None,
        "time_s": {"structure": structure_s, "mapping": mapping_s},
    }
    if comm.rank == 0:
        _write_outputs(out_dir, np.array(series_t), tips, reactions, stresses, np.array(totals),
                       case)
    log0(f"structure: {analysis} over {len(times)} fluid frames, peak tip displacement "
         f"{metrics['tip_displacement_max_m']:.4g} m, peak von Mises "
         f"{metrics['max_von_mises_Pa']:.4g} Pa")
    return {"structure": metrics, "coupling": coupling}


def _dynamic_history(cfg, model, times, tractions, load_vector, record, writer, comm) -> None:
    """Newmark over [t_0, t_last] with the tractions linear in time between frames."""
    times = np.asarray(times)

    def traction_at(t):
        if comm.rank != 0:
            return None
        k = int(np.clip(np.searchsorted(times, t) - 1, 0, len(times) - 2)) if len(
            times) > 1 else 0
        if len(times) == 1:
            return tractions[0]
        w = float(np.clip((t - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0))
        return (1.0 - w) * tractions[k] + w * tractions[k + 1]

    solver = model.dynamic(cfg.dt, cfg.time_integrator, cfg.rho_infinity)
    load = load_vector(traction_at(times[0]))
    solver.initialize(load, t=float(times[0]))
    record(solver.t, solver.base_reaction())
    writer.write(solver.t)
    steps = int(round((times[-1] - times[0]) / cfg.dt))
    for n in range(1, steps + 1):
        load.destroy()
        load = load_vector(traction_at(times[0] + n * cfg.dt))
        solver.step(load)
        record(solver.t, solver.base_reaction())
        if n % cfg.output_every == 0 or n == steps:
            writer.write(solver.t)
    load.destroy()


def _write_outputs(out_dir, t, tips, reactions, stresses, totals, case: CaseConfig) -> None:
    _write_csv(out_dir / "structure_top_displacement.csv", ["t", "ux", "uy", "uz"],
               np.column_stack([t, tips]))
    _write_csv(out_dir / REACTION_SERIES_NAME, list(REACTION_COLUMNS),
               np.column_stack([t, reactions]))
    _write_csv(out_dir / STRESS_SERIES_NAME, list(STRESS_COLUMNS), np.column_stack([t, stresses]))
    _write_csv(out_dir / "interface_mapping.csv",
               ["t", "Fx_fluid", "Fy_fluid", "Fz_fluid", "Mx_fluid", "My_fluid", "Mz_fluid",
                "Fx_structure", "Fy_structure", "Fz_structure", "Mx_structure", "My_structure",
                "Mz_structure"], totals)
    name = case.case.name
    _plot(out_dir / "structure_top_displacement.png",
          {"ux (in-line)": (t, tips[:, 0], "-"), "uy (cross-flow)": (t, tips[:, 1], "-")},
          "t [s]", "tip displacement [m]", f"{name}: pier top displacement")
    _plot(out_dir / "structure_stress.png",
          {"von Mises": (t, stresses[:, 0], "-"), "shear": (t, stresses[:, 1], "-")},
          "t [s]", "peak stress [Pa]", f"{name}: peak stresses in the pier")
