"""The DFG 2D-1 finite-element reference: its drag split and wall pressure, kept with the runs.

``python -m coupling.fem_reference [OUT]`` meshes the DFG channel at four sizes
(:data:`MESH_LEVELS`), solves the steady flow on each (:mod:`structure.flow_reference`) and
writes ``OUT/summary.json`` (default ``docs/runs/dfg-2d-1-fem``): one row per mesh with its
cD, cL, Δp and the pressure and viscous parts of cD, the finest mesh's pressure on the
cylinder at :data:`WALL_ANGLES` (for the SPH runs' surface pressures to be compared with),
and the provenance (commit) as a run's. It takes about two minutes on one core.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from coupling.output import provenance

#: (body_size, far_size) of the meshes, in m: D/20 to D/160 on the cylinder
MESH_LEVELS = ((0.005, 0.03), (0.0025, 0.02), (0.00125, 0.015), (0.000625, 0.01))
#: The angles (degrees from the rear stagnation point, anticlockwise) of the wall pressure
WALL_ANGLES = np.arange(0.0, 360.0, 1.0)
#: Where the reference is kept, as a run
DEFAULT_OUT = Path(__file__).resolve().parent.parent / "docs" / "runs" / "dfg-2d-1-fem"


def dfg_reference(out_dir: str | Path = DEFAULT_OUT,
                  levels: tuple[tuple[float, float], ...] = MESH_LEVELS) -> dict:
    """Solve the DFG 2D-1 flow on each mesh of ``levels`` and write ``out_dir/summary.json``."""
    from meshes.channel import dfg_channel_msh
    from structure.flow_reference import DFG_2D_1, solve_dfg_channel

    out_dir = Path(out_dir)
    radius = 0.5 * DFG_2D_1["diameter"]
    angles = np.radians(WALL_ANGLES)
    wall = np.asarray(DFG_2D_1["center"]) + radius * np.column_stack([np.cos(angles),
                                                                     np.sin(angles)])
    rows, wall_pressure = [], []
    with tempfile.TemporaryDirectory() as scratch:
        for i, (body_size, far_size) in enumerate(levels):
            msh = dfg_channel_msh(Path(scratch) / f"dfg_{i}.msh", body_size=body_size,
                                  far_size=far_size)
            start = time.perf_counter()
            finest = i == len(levels) - 1
            forces = solve_dfg_channel(msh, pressure_probes=wall if finest else None)
            row = forces.as_dict()
            probes = row.pop("probe_pressure")
            row.pop("probe_velocity")
            if finest:
                wall_pressure = list(probes)
            rows.append({"body_size_m": body_size, "far_size_m": far_size,
                         "diameter_over_body_size": DFG_2D_1["diameter"] / body_size,
                         **row, "solve_s": time.perf_counter() - start})
    summary = {
        "case": "dfg-2d-1 (finite-element reference)",
        "status": "completed",
        "method": "steady Navier-Stokes, Taylor-Hood P2-P1 on curved (second-order) "
                  "triangles, Newton with LU (structure.flow_reference)",
        "parameters": {**DFG_2D_1, "center": list(DFG_2D_1["center"]), "density": 1.0},
        "rows": rows,
        "wall_pressure": {"angle_deg": WALL_ANGLES.tolist(), "pressure": wall_pressure,
                          "note": "kinematic pressure p/rho in m^2/s^2 of the finest mesh, "
                                  "at the angle from the rear stagnation point"},
        "provenance": provenance(threads=1),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def finest(summary: dict) -> dict:
    """The reference's finest-mesh row."""
    return summary["rows"][-1]


def wall_pressure_at(summary: dict, angle_rad: np.ndarray) -> np.ndarray:
    """The reference's kinematic wall pressure at angles (radians from the rear stagnation
    point), interpolated periodically in the angle."""
    table = summary["wall_pressure"]
    return np.interp(np.mod(angle_rad, 2.0 * math.pi), np.radians(table["angle_deg"]),
                     table["pressure"], period=2.0 * math.pi)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default=str(DEFAULT_OUT))
    args = parser.parse_args(argv)
    summary = dfg_reference(args.out)
    for row in summary["rows"]:
        print(f"D/{row['diameter_over_body_size']:.0f}: cD {row['cd']:.6f} (pressure "
              f"{row['cd_pressure']:.4f}, viscous {row['cd_viscous']:.4f}), cL {row['cl']:.6f}, "
              f"dp {row['delta_p']:.5f}, {row['cells']} cells, {row['solve_s']:.1f} s")


if __name__ == "__main__":
    main()
