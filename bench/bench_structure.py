"""Structure solve time against cell count, serial against ``mpirun -n 2``.

    .venv/bin/python bench/bench_structure.py                      # 1e4 ... 2e5 cells
    .venv/bin/python bench/bench_structure.py --cells 1e4 3e4 --solver direct

Each point runs the ``cantilever-uniform`` pier (P2, static) through the structure stage in a
fresh process, once serial and once on 2 ranks, and records the stiffness assembly, the solver
set-up (factorisation or AMG hierarchy) and the solve. The mesh size for a target cell count
comes from cells ~ 4929 (0.1 m / h)^3, measured on this geometry. Results go to
``bench/out/structure.json`` (``--out``). The 2e5-cell point takes minutes and several GB:
run it once.

The issue's target is a speed-up of at least 1.6 on 2 ranks at 2e5 cells. A speed-up measured
on a machine whose 2 cores are also busy with other work says little; the JSON records the
load average at the start of each run.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "cantilever-uniform"
CELLS_AT_0_1 = 4929  # P2 cells of the pier at mesh_size = 0.1 m


def mesh_size_for(cells: float) -> float:
    """Mesh size (m) that gives about ``cells`` tetrahedra on the pier."""
    return round(0.1 * (CELLS_AT_0_1 / cells) ** (1.0 / 3.0), 5)


def run(ranks: int, mesh_size: float, solver: str, out: pathlib.Path) -> dict:
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1", OMP_NUM_THREADS="1")
    command = [sys.executable, "-m", "coupling.structure_stage", str(CASE), "--out", str(out),
               "--no-fields", "--set", f"structure.mesh_size={mesh_size}",
               "--set", 'structure.analysis="static"',
               "--set", f'structure.linear_solver="{solver}"']
    if ranks > 1:
        command = ["mpirun", "-n", str(ranks), *command]
    load = os.getloadavg()[0]
    start = time.perf_counter()
    subprocess.run(command, cwd=ROOT, env=env, check=True, capture_output=True, text=True)
    wall = time.perf_counter() - start
    metrics = json.loads((out / "structure_metrics.json").read_text())
    t = metrics["timings_s"]
    return {
        "ranks": ranks,
        "num_cells": metrics["num_cells"],
        "num_dofs": metrics["num_dofs"],
        "assembly_s": t["stiffness_assembly_s"],
        "solver_setup_s": t["static_setup_s"],
        "solve_s": t["static_solve_s"],  # includes the set-up
        "process_wall_s": wall,
        "tip_deflection_error_rel": metrics["tip_deflection_error_rel"],
        "load_average_at_start": load,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cells", type=float, nargs="+", default=[1e4, 3e4, 1e5, 2e5])
    parser.add_argument("--solver", choices=("iterative", "direct"), default="iterative")
    parser.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--out", type=pathlib.Path,
                        default=ROOT / "bench" / "out" / "structure.json")
    args = parser.parse_args(argv)
    work = args.out.parent / "structure_runs"
    rows = []
    for cells in args.cells:
        size = mesh_size_for(cells)
        runs = {}
        for ranks in args.ranks:
            # The first run of a size generates its mesh (cached, not timed by the stage).
            runs[ranks] = run(ranks, size, args.solver, work / f"h{size}_n{ranks}")
            print(json.dumps(runs[ranks]), flush=True)
        row = {"target_cells": cells, "mesh_size_m": size, "runs": list(runs.values())}
        if 1 in runs and 2 in runs:
            row["speedup_solve_2_ranks"] = runs[1]["solve_s"] / runs[2]["solve_s"]
            row["speedup_assembly_2_ranks"] = runs[1]["assembly_s"] / runs[2]["assembly_s"]
        rows.append(row)
    result = {"benchmark": "structure static solve, cantilever-uniform pier, P2",
              "solver": args.solver, "machine": platform.node(), "cpus": os.cpu_count(),
              "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
