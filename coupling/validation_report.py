"""Regenerate docs/validation.md from the validation runs' summary.json files.

``make validate`` runs the production cases into ``docs/runs/<run>/`` and then this module,
so that no number in docs/validation.md is typed by hand. Each table row names the commit that
produced it (from the run's provenance).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from coupling.monitors import MARTIN_MOYCE_SERIES, read_reference_series

REPO = Path(__file__).resolve().parents[1]
RUNS = REPO / "docs" / "runs"
IMAGES = REPO / "docs" / "img"
INTEGRATORS = ["beeman", "symplectic", "verlet", "predictor_corrector"]


def _load(run: str) -> dict | None:
    path = RUNS / run / "summary.json"
    if not path.exists():
        return None
    return json.loads(path.read_text())


def _rev(summary: dict) -> str:
    prov = summary.get("provenance", {})
    rev = str(prov.get("git_revision", "unknown"))[:10]
    mark = " (see provenance notes)" if prov.get("note") else ""
    return rev + ("+dirty" if prov.get("git_dirty") else "") + mark


def provenance_notes(lines: list[str]) -> None:
    """Each run's ``provenance.note`` (what a +dirty run differed by), from its summary.json."""
    rows = []
    for path in sorted(RUNS.glob("*/summary.json")):
        note = json.loads(path.read_text()).get("provenance", {}).get("note")
        if note:
            rows.append(f"- `{path.parent.name}`: {note}")
    if rows:
        lines += ["## Provenance notes", "", *rows, ""]


def _pct(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{100 * value:.1f} %"


def _missing(run: str) -> str:
    return f"| {run} | not run yet (`make validate`) |"


def dam_break_section(lines: list[str]) -> None:
    lines += [
        "## Dam break (Martin & Moyce 1952), 2D — our version of the paper's Table 2",
        "",
        "Surge front Z = x/a against T = t·sqrt(2g/a) for a = 2.25 in, compared at Martin & "
        "Moyce's points with T ≤ 3 (target: within 10 % at a/dp = 100). Cost is the wall time "
        "of the whole run and the particle-steps per second of its time loop, on the 2-core "
        "development machine.",
        "",
        "| integrator | rate evaluations/step | max error | mean error | signed errors at T = "
        "0.83, 1.22, 2.00, 2.55 | steps | wall time | particle-steps/s | commit |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in INTEGRATORS:
        s = _load(f"dam-break-2d-{name}")
        if s is None:
            lines.append(_missing(f"dam-break-2d-{name}"))
            continue
        m = s["metrics"]
        signed = ", ".join(f"{100 * x:+.1f} %" for x in m.get("front_error_signed_rel", []))
        lines.append(
            f"| {name} | {s['rate_evaluations_per_step']} | {_pct(m['front_error_max_rel'])} | "
            f"{_pct(m['front_error_mean_rel'])} | {signed} | {s['steps']} | "
            f"{s['wall_time_s']:.0f} s | {s['particle_steps_per_s']:.3g} | {_rev(s)} |"
        )
    lines += ["", "![surge fronts](img/dam_break_fronts.png)", ""]
    lines += [
        "### Convergence in dp (Symplectic)",
        "",
        "| a/dp | particles | max error | mean error | Z at T = 2.00 | wall time | commit |",
        "|---|---|---|---|---|---|---|",
    ]
    for per_a, run in ((25, "dam-break-2d-symplectic-per-a-25"),
                       (50, "dam-break-2d-symplectic-per-a-50"),
                       (100, "dam-break-2d-symplectic")):
        s = _load(run)
        if s is None:
            lines.append(_missing(run))
            continue
        m = s["metrics"]
        z2 = _front_at(RUNS / run, 1.997)
        lines.append(
            f"| {per_a} | {s['particles']['total']} | {_pct(m['front_error_max_rel'])} | "
            f"{_pct(m['front_error_mean_rel'])} | {z2:.3f} (M&M 2.292) | "
            f"{s['wall_time_s']:.0f} s | {_rev(s)} |"
        )
    lines.append("")
    s3, s2 = _load("dam-break-3d"), _load("dam-break-2d-per-a-20")
    lines += ["### 3D against 2D (a/dp = 20)", ""]
    if s3 is None or s2 is None:
        lines += ["not run yet (`make validate`)", ""]
    else:
        diff = _front_difference(RUNS / "dam-break-3d", RUNS / "dam-break-2d-per-a-20")
        lines += [
            f"The 3D front (free-slip side walls, {s3['particles']['total']} particles, "
            f"{s3['wall_time_s']:.0f} s) differs from the 2D front by at most {_pct(diff)} for "
            f"0.5 < T ≤ 3 (target 10 %). 3D error against Martin & Moyce: "
            f"{_pct(s3['metrics']['front_error_max_rel'])}. Commit {_rev(s3)}.",
            "",
        ]


def _front(run_dir: Path) -> np.ndarray | None:
    path = run_dir / "surge_front.csv"
    if not path.exists():
        return None
    data = np.genfromtxt(path, delimiter=",", names=True)
    return np.column_stack([data["T"], data["Z"]])


def _front_at(run_dir: Path, t: float) -> float:
    front = _front(run_dir)
    return float(np.interp(t, front[:, 0], front[:, 1])) if front is not None else math.nan


def _front_difference(dir_3d: Path, dir_2d: Path) -> float:
    f3, f2 = _front(dir_3d), _front(dir_2d)
    t = f2[(f2[:, 0] > 0.5) & (f2[:, 0] <= 3.0), 0]
    z2 = np.interp(t, f2[:, 0], f2[:, 1])
    z3 = np.interp(t, f3[:, 0], f3[:, 1])
    return float(np.max(np.abs(z3 - z2) / z2))


def hydrostatic_section(lines: list[str]) -> None:
    lines += [
        "## Hydrostatic tank, 2D",
        "",
        "Targets: bottom pressure within 2 % of ρ0·g·(H − z) after 4 s; largest speed after 1 s "
        "below 1 % of sqrt(gH); mass exact; the 1e5-step run stays stable.",
        "",
        "| run | dp | steps | bottom pressure error | max speed / sqrt(gH) | mass change | "
        "wall time | commit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for run in ("hydrostatic-2d", "hydrostatic-2d-long"):
        s = _load(run)
        if s is None:
            lines.append(_missing(run))
            continue
        m = s["metrics"]
        lines.append(
            f"| {run} | {s['config']['fluid']['dp']} m | {s['steps']} | "
            f"{_pct(m['bottom_pressure_error_rel'])} | "
            f"{_pct(m['max_speed_after_settling_over_sqrt_gH'])} | {m['mass_change_rel']:.1e} | "
            f"{s['wall_time_s']:.0f} s | {_rev(s)} |"
        )
    lines.append("")


def plot_fronts() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for name in INTEGRATORS:
        front = _front(RUNS / f"dam-break-2d-{name}")
        if front is not None:
            ax.plot(front[:, 0], front[:, 1], label=name)
    ref = read_reference_series(MARTIN_MOYCE_SERIES)
    ax.plot(ref[:, 0], ref[:, 1], "ko", mfc="none", label="Martin & Moyce, a = 2.25 in")
    ax.axvline(3.0, color="0.7", lw=0.8)
    ax.set_xlim(0, 3.6)
    ax.set_ylim(0, 5)
    ax.set_xlabel("T = t·sqrt(2g/a)")
    ax.set_ylabel("Z = x_front / a")
    ax.legend()
    ax.set_title("Dam break, a/dp = 100")
    fig.tight_layout()
    IMAGES.mkdir(parents=True, exist_ok=True)
    fig.savefig(IMAGES / "dam_break_fronts.png", dpi=120)
    plt.close(fig)


STRUCTURE_RUNS = (
    ("cantilever-uniform", "uniform load, static (and dry modal)"),
    ("cantilever-tip", "tip force, static"),
    ("cantilever-wet-3m", "modal, wetted to 3 m of 5 m"),
    ("cantilever-wet-5m", "modal, fully wetted"),
    ("cantilever-wet-3m-steel-pile", "modal, hollow steel pile wetted to 3 m"),
)


def _signed_pct(value) -> str:
    if value is None:
        return "–"
    return f"{100 * value:+.2f} %"


def structure_section(lines: list[str]) -> None:
    """The cantilever production runs (sphfsi structure) and the P1/P2 mesh-convergence
    tables, from docs/runs."""
    lines += [
        "## Structure: cantilever pier (dolfinx)",
        "",
        "`cases/cantilever-uniform` and `cases/cantilever-tip` (D = 0.5 m, L = 5 m, concrete) "
        "on the production mesh (P2, h = 0.1 m) against Euler-Bernoulli + Timoshenko shear "
        "(Cowper κ) for the tip deflection (target: within 1 %) and the beam's first bending "
        "frequency (targets: within 2 % dry, 3 % wet, the added mass ρπD²/4 on the wetted "
        "length).",
        "",
        "| run | analysis | tip deflection error | first frequency (Hz) | frequency error | "
        "equilibrium error | wall time | commit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for run, what in STRUCTURE_RUNS:
        s = _load(run)
        if s is None:
            lines.append(_missing(run))
            continue
        m = s["metrics"]
        freqs = m.get("natural_frequencies_hz") or []
        first = f"{freqs[0]:.4g}" if freqs else "–"
        equilibrium = m.get("equilibrium_error_rel")
        lines.append(
            f"| {run} | {what} | {_signed_pct(m.get('tip_deflection_error_rel'))} | {first} | "
            f"{_signed_pct(m.get('frequency_error_rel'))} | "
            f"{'–' if equilibrium is None else f'{equilibrium:.1e}'} | "
            f"{s['wall_time_s']:.0f} s | {_rev(s)} |")
    lines.append("")
    for case in ("cantilever-uniform", "cantilever-tip"):
        path = RUNS / f"{case}-mesh-convergence" / "mesh_convergence.json"
        if not path.exists():
            lines += [f"### {case}: mesh convergence", "", _missing(f"{case}-mesh-convergence"),
                      ""]
            continue
        table = (path.with_suffix(".md")).read_text()
        commit = _rev(json.loads(path.read_text()))
        lines += [f"### {case}: mesh convergence (commit {commit})", "", table, ""]


def main() -> None:
    lines = [
        "# Validation",
        "",
        "Generated by `make validate` (`python -m coupling.validation_report`) from the "
        "summary.json of each run in `docs/runs/`; do not edit by hand. References: "
        "`../shared/references/README.md`. Each row names the commit it ran from; `+dirty` "
        "means the run saw files that differed from that commit (for the runs recorded at "
        "ce037ea: only the untracked run outputs, which counted as dirty then).",
        "",
    ]
    dam_break_section(lines)
    hydrostatic_section(lines)
    from coupling.flow_report import flow_sections

    flow_sections(lines, _load, _missing, _rev, _pct, RUNS, IMAGES)
    structure_section(lines)
    from coupling.coupling_report import coupling_sections

    coupling_sections(lines, _load, _missing, _rev, IMAGES, RUNS)
    notes = RUNS / "notes.md"
    if notes.exists():
        lines += [notes.read_text()]
    provenance_notes(lines)
    plot_fronts()
    (REPO / "docs" / "validation.md").write_text("\n".join(lines) + "\n")
    update_readme_summary(lines)


README_BEGIN = "<!-- BEGIN VALIDATION SUMMARY (python -m coupling.validation_report) -->"
README_END = "<!-- END VALIDATION SUMMARY -->"


def update_readme_summary(lines: list[str]) -> None:
    """Copy the dam-break table (the paper's Table 2 with cost) into the README."""
    start = next((i for i, line in enumerate(lines) if line.startswith("| integrator")), None)
    if start is None:
        return
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    table = "\n".join(["Dam break against Martin & Moyce (a/dp = 100, T ≤ 3):", "",
                        *lines[start:end]])
    readme = REPO / "README.md"
    text = readme.read_text()
    if README_BEGIN in text and README_END in text:
        head, rest = text.split(README_BEGIN, 1)
        _, tail = rest.split(README_END, 1)
        readme.write_text(f"{head}{README_BEGIN}\n{table}\n{README_END}{tail}")


if __name__ == "__main__":
    main()
