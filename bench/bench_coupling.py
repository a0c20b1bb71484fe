"""The cost of coupling: time per coupling window in the fluid, the structure and the mapping,
one-way against two-way, and the one-way structure stage serial against ``mpirun -n 2``.

    .venv/bin/python bench/bench_coupling.py [--end 0.3] [--dp 0.025]

Runs ``cases/pier-current-oneway`` coarse (D/dp = 4, 0.005 s windows, the dynamic pier) through
the CLI one-way and two-way, then re-runs the one-way structure stage on the stored history on 1
and 2 ranks (``sphfsi structure --from-fluid``). Writes ``bench/out/coupling.json``. Compare
the ratios within one run of this script: the machine is shared, so absolute times drift.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "pier-current-oneway"
SPHFSI = pathlib.Path(sys.executable).with_name("sphfsi")
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1")


def run(args: list[str], ranks: int = 1) -> float:
    command = [str(SPHFSI), *args]
    if ranks > 1:
        command = ["mpirun", "-n", str(ranks), *command]
    start = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, env=ENV, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--end", type=float, default=0.3)
    parser.add_argument("--dp", type=float, default=0.025)
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "bench" / "out")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    sets = [f"fluid.dp={args.dp}", f"time.end={args.end}", "output.snapshots=false",
            "coupling.interval=0.005", "structure.dt=0.005"]
    rows = {}
    for mode in ("one-way", "two-way"):
        out = args.out / f"coupling-{mode}"
        command = ["run", str(CASE), "--out", str(out), "--force"]
        for s in [*sets, f"coupling.mode={mode}"]:
            command += ["--set", s]
        wall = run(command)
        summary = json.loads((out / "summary.json").read_text())
        c = summary["metrics"]["coupling"]
        windows = c.get("windows") or c.get("frames")
        rows[mode] = {
            "wall_s": wall,
            "windows": windows,
            "time_s": c["time_s"],
            "per_window_ms": {k: 1e3 * (v or 0.0) / windows for k, v in c["time_s"].items()},
            "tip_displacement_rms_m": summary["metrics"]["structure"]["tip_displacement_rms_m"],
        }
        print(f"{mode}: {wall:.1f} s, per window (ms): "
              f"{ {k: round(v, 3) for k, v in rows[mode]['per_window_ms'].items()} }", flush=True)
    stage = {}
    history_dir = args.out / "coupling-one-way"
    for ranks in (1, 2):
        wall = run(["structure", str(CASE), "--out", str(history_dir), "--from-fluid",
                    *sum((["--set", s] for s in sets), [])], ranks)
        metrics = json.loads((history_dir / "summary.json").read_text())["metrics"]
        stage[f"{ranks}_ranks"] = {"wall_s": wall,
                                   "structure_s": metrics["coupling"]["time_s"]["structure"],
                                   "mapping_s": metrics["coupling"]["time_s"]["mapping"]}
        print(f"structure --from-fluid on {ranks} rank(s): {wall:.1f} s", flush=True)
    result = {
        "case": "pier-current-oneway (coarse)", "settings": sets, "modes": rows,
        "structure_from_fluid": stage,
        "two_way_over_one_way_wall": rows["two-way"]["wall_s"] / rows["one-way"]["wall_s"],
        "load_average": os.getloadavg(),
    }
    (args.out / "coupling.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
