"""A finite-element reference for Turek & Hron's cylinder with its bar: the bar's own load.

Turek & Hron (2006) publish, for the steady flow at Re 20, the drag and lift on the cylinder
with its bar held rigid (CFD1: 14.29 and 1.119 N/m) and, with the bar elastic (FSI1), the tip
displacement (uy 0.8209 mm, ux 0.0227 mm) with drag 14.295 and lift 0.7638 N/m. They do not
publish how the load divides between the cylinder and the bar, nor along the bar, which is
what bends it. The SPH runs of ``cases/turek-hron-fsi1`` give the bar's own lift and root
moment (their base reaction), so the question of whether their tip deflection misses through
the fluid's load on the bar or through the structure needs that split. This module computes
it on the same geometry:

- **CFD1** (rigid bar): the steady Navier-Stokes flow of :mod:`structure.flow_reference`
  (Taylor-Hood P2-P1, Newton) on the channel of :func:`meshes.channel.dfg_channel_msh` with
  the bar, at :data:`CFD1_LEVELS`; the totals are checked against the published CFD1 values,
  and the bar's lift, root moment and strip loads are the reference for the one-way runs (a
  rigid bar in the flow). The static tip deflection that load gives on the case's own bar
  model (``[structure]`` of the case, solved statically) is the one-way runs' reference.
- **FSI1** (elastic bar, steady): the same flow on the bar bent by the case's bar model under
  that flow's load (the mesh's nodes moved with the bar: :func:`structure.flow_reference.
  bend_bar`), iterated to a fixed point (relaxed: the lift falls as the bar bends). Its
  tip displacement, drag and lift are checked against the published FSI1 values; then its
  bar load is the reference for the two-way runs' base reaction.

Loads reach the bar model as point forces, the force on each face's strip of
:data:`STRIP_WIDTH` at the strip's middle (the error of lumping is of order the strip's width
squared in the tip deflection). The deflection the flow sees is the bar's middle line moved
across the flow; its slope is below 1 % here, so the faces' tilt is neglected.

``python -m coupling.turek_hron_reference [OUT]`` writes ``OUT/summary.json`` (default
``docs/runs/turek-hron-fem``), about 2 minutes on one core.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from coupling.coupling_report import FSI1_REFERENCE
from coupling.output import provenance

REPO = Path(__file__).resolve().parents[1]
#: The case whose bar model (``[structure]``) the reference bends
CASE_TOML = REPO / "cases" / "turek-hron-fsi1" / "case.toml"
DEFAULT_OUT = REPO / "docs" / "runs" / "turek-hron-fem"
#: Turek & Hron's channel (2.5 x 0.41 m; the cylinder as DFG 2D-1's) and bar, ρ = 1000 kg/m³
CHANNEL = {"length": 2.5, "bar_tip_x": 0.6, "bar_thickness": 0.02}
DENSITY = 1000.0
MEAN_SPEED = 0.2
#: Published (Turek & Hron 2006): CFD1, the rigid bar, and FSI1
CFD1_REFERENCE = {"drag": 14.29, "lift": 1.119}
#: (body_size, far_size) in m: D/20 to D/80 on the body
CFD1_LEVELS = ((0.005, 0.03), (0.0025, 0.02), (0.00125, 0.015))
FSI1_LEVELS = ((0.005, 0.03), (0.0025, 0.02))
STRIP_WIDTH = 0.005
#: the bent bar's middle line, sampled for the mesh at this many points along it
CENTRELINE_SAMPLES = 71


def bar_root() -> tuple[float, float]:
    """Where the bar's faces meet the cylinder: the bar model's clamped end (its middle)."""
    from structure.flow_reference import DFG_2D_1

    cx, cy = DFG_2D_1["center"]
    radius, half = 0.5 * DFG_2D_1["diameter"], 0.5 * CHANNEL["bar_thickness"]
    return (cx + math.sqrt(radius**2 - half**2), cy)


def strip_edges() -> np.ndarray:
    """x edges of the strips, from the root past the tip face (so that it falls in the last)."""
    root = bar_root()[0]
    count = math.ceil((CHANNEL["bar_tip_x"] - root) / STRIP_WIDTH)
    return np.append(root + STRIP_WIDTH * np.arange(count), CHANNEL["bar_tip_x"] + 1e-3)


def newtons(coefficient: float) -> float:
    """A force coefficient as N/m: c ρ Ū² D / 2."""
    from structure.flow_reference import DFG_2D_1

    return coefficient * 0.5 * DENSITY * MEAN_SPEED**2 * DFG_2D_1["diameter"]


class BarModel:
    """The case's bar (its ``[structure]``), solved statically under point forces given in
    the flow's frame; its root is :func:`bar_root`."""

    def __init__(self, scratch: Path):
        from mpi4py import MPI

        from coupling.structure_stage import build_model, load_structure_config

        self.cfg = load_structure_config(CASE_TOML)
        self.model, *_ = build_model(self.cfg, scratch, MPI.COMM_SELF, lambda _message: None)
        self.stations = np.linspace(0.0, self.cfg.length, CENTRELINE_SAMPLES)
        line = np.column_stack([self.stations, np.zeros((CENTRELINE_SAMPLES, 2))])
        self._centreline = self.model.point_locator(line)

    def tip(self, u) -> np.ndarray:
        """The displacement (3,) of the middle of the tip (Turek & Hron's point A) in ``u``."""
        return self._centreline(u)[-1]

    def deflect(self, strip_force: np.ndarray) -> np.ndarray:
        """The middle line's displacement (CENTRELINE_SAMPLES, 3) under the strips' forces
        (n, 4: fx, fy on the upper face, then on the lower one, in N/m)."""
        edges = strip_edges()
        middle = 0.5 * (edges[:-1] + edges[1:]) - bar_root()[0]
        half = 0.5 * self.cfg.thickness
        points = np.concatenate([np.column_stack([middle, np.full_like(middle, side),
                                                  np.zeros_like(middle)])
                                 for side in (half, -half)])
        forces = np.concatenate([np.column_stack([strip_force[:, 2 * k],
                                                  strip_force[:, 2 * k + 1],
                                                  np.zeros(len(middle))]) for k in (0, 1)])
        u = self.model.solve_static(self.model.nodal_load(points, forces))
        return self._centreline(u)


def bar_mesh(scratch: Path, level: tuple[float, float]) -> Path:
    """The channel with the straight bar, meshed once per level (:func:`_solve` bends it)."""
    from meshes.channel import dfg_channel_msh

    body_size, far_size = level
    return dfg_channel_msh(scratch / f"turek_hron_{body_size}.msh", body_size=body_size,
                           far_size=far_size, **CHANNEL)


def _solve(msh: Path, level: tuple[float, float],
           deflection: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    from structure.flow_reference import solve_dfg_channel

    start = time.perf_counter()
    forces = solve_dfg_channel(msh, bar_root=bar_root(), bar_strip_edges=strip_edges(),
                               bar_deflection=deflection)
    return {"body_size_m": level[0], "far_size_m": level[1],
            "drag_n_m": newtons(forces.cd), "lift_n_m": newtons(forces.cl),
            "bar_fx_n_m": DENSITY * forces.bar_force[0],
            "bar_fy_n_m": DENSITY * forces.bar_force[1],
            "bar_root_moment_n": DENSITY * forces.bar_root_moment,
            "bar_strip_force_n_m": (DENSITY * np.asarray(forces.bar_strip_force)).tolist(),
            "cells": forces.cells, "dofs": forces.dofs,
            "newton_iterations": forces.newton_iterations,
            "solve_s": time.perf_counter() - start}


def rigid_bar(scratch: Path, level: tuple[float, float], bar: BarModel) -> dict:
    """CFD1 on one mesh, with the static tip displacement its bar load gives on ``bar``."""
    row = _solve(bar_mesh(scratch, level), level)
    tip = bar.deflect(np.asarray(row["bar_strip_force_n_m"]))[-1]
    return {**row, "tip_ux_m": float(tip[0]), "tip_uy_m": float(tip[1])}


def elastic_bar(scratch: Path, level: tuple[float, float], bar: BarModel, *,
                relaxation: float = 0.3, tolerance: float = 2e-4,
                max_iterations: int = 20) -> dict:
    """FSI1's steady state on one mesh: the flow on the bent bar and the bar under that flow's
    load, iterated until the tip's uy changes by less than ``tolerance`` of itself.

    The iteration map's secant slope is about -0.9 (bending the bar up lowers its lift), so
    the plain fixed point oscillates and converges slowly; Aitken's relaxation (Küttler &
    Wall 2008) ω_{k+1} = -ω_k r_k·(r_{k+1} - r_k) / |r_{k+1} - r_k|², r the residual of the
    middle line's uy, from ``relaxation``, converges in about six iterations."""
    xs = bar_root()[0] + bar.stations
    msh = bar_mesh(scratch, level)
    shape = np.zeros((CENTRELINE_SAMPLES, 3))
    history, residual, omega = [], None, relaxation
    for _ in range(max_iterations):
        deflection = None if not np.any(shape) else (xs, shape[:, 1] - shape[0, 1])
        row = _solve(msh, level, deflection)
        target = bar.deflect(np.asarray(row["bar_strip_force_n_m"]))
        history.append({"tip_uy_m": float(shape[-1, 1]), "lift_n_m": row["lift_n_m"],
                        "next_tip_uy_m": float(target[-1, 1]), "relaxation": omega})
        change = target[-1, 1] - shape[-1, 1]
        if abs(change) < tolerance * abs(target[-1, 1]):
            break
        new_residual = (target - shape)[:, 1]
        if residual is not None:
            step = new_residual - residual
            omega = -omega * float(residual @ step) / float(step @ step)
        residual = new_residual
        shape = shape + omega * (target - shape)
    else:
        raise RuntimeError(f"FSI1 did not reach its fixed point in {max_iterations} iterations "
                           f"on the {level} mesh: the last tip uy change was {change:.3e} m")
    return {**row, "tip_ux_m": float(target[-1, 0]), "tip_uy_m": float(target[-1, 1]),
            "iterations": history}


def turek_hron_reference(out_dir: str | Path = DEFAULT_OUT,
                         cfd1_levels=CFD1_LEVELS, fsi1_levels=FSI1_LEVELS) -> dict:
    """Solve CFD1 and FSI1 on each of their meshes and write ``out_dir/summary.json``."""
    out_dir = Path(out_dir)
    with tempfile.TemporaryDirectory() as scratch_name:
        scratch = Path(scratch_name)
        bar = BarModel(scratch)
        cfd1 = [rigid_bar(scratch, level, bar) for level in cfd1_levels]
        fsi1 = [elastic_bar(scratch, level, bar) for level in fsi1_levels]
    summary = {
        "case": "turek-hron (finite-element reference)",
        "status": "completed",
        "method": "steady Navier-Stokes, Taylor-Hood P2-P1 on curved (second-order) triangles, "
                  "Newton with LU (structure.flow_reference); the bar: cases/turek-hron-fsi1's "
                  "[structure], static, loaded by the strips' forces "
                  "(coupling.turek_hron_reference)",
        "parameters": {**CHANNEL, "density": DENSITY, "mean_speed": MEAN_SPEED,
                       "bar_root": list(bar_root()), "strip_edges": strip_edges().tolist()},
        "references": {"cfd1": CFD1_REFERENCE, "fsi1": FSI1_REFERENCE},
        "cfd1": cfd1,
        "fsi1": fsi1,
        "provenance": provenance(threads=1),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default=str(DEFAULT_OUT))
    args = parser.parse_args(argv)
    summary = turek_hron_reference(args.out)
    for name in ("cfd1", "fsi1"):
        for row in summary[name]:
            print(f"{name} at {row['body_size_m']} m: drag {row['drag_n_m']:.4f}, lift "
                  f"{row['lift_n_m']:.5f} N/m; bar lift {row['bar_fy_n_m']:.5f} N/m, root "
                  f"moment {row['bar_root_moment_n']:.6f} N m/m; tip uy "
                  f"{1e3 * row['tip_uy_m']:.5f} mm, ux {1e3 * row['tip_ux_m']:.5f} mm")


if __name__ == "__main__":
    main()
