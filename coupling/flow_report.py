"""The flow sections of docs/validation.md (see :mod:`coupling.validation_report`): Poiseuille,
DFG 2D-1, cylinders at Re 20/100/200 with the speed-versus-accuracy study, the paper's Table 3
currents with their lift plots, and the stability extremes. Every number comes from a run's
summary.json in docs/runs/."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from coupling.config import config_from_table
from coupling.flow_monitors import cross_flow_blockage
from coupling.force_analysis import (
    blockage_corrected,
    crossing_strouhal,
    first_order_limit,
    richardson_extrapolation,
)

BANDS = {
    "cylinder-re20": {"cd_mean": (2.00, 2.22)},
    "cylinder-re100": {"cd_mean": (1.33, 1.38), "cl_amplitude": (0.25, 0.34),
                       "strouhal": (0.160, 0.175)},
    "cylinder-re200": {"cd_mean": (1.17, 1.40), "cl_amplitude": (0.50, 0.75),
                       "strouhal": (0.19, 0.20)},
}
#: a case's run with the first scheme, where it is not named ``<case>-cubic``
FIRST_SCHEME_RUNS = {"cylinder-re100": "cylinder-re100-d-over-dp-20-verlet-cubic"}
#: runs of a case shown under it with its scheme: at another D/dp (Re 100 has its own table),
#: or continued past the case's end
CASE_VARIANT_RUNS = {"cylinder-re20": ("cylinder-re20-d-over-dp-10-linear",),
                     "cylinder-re100": ("cylinder-re100-linear",
                                        "cylinder-re100-d-over-dp-10-verlet-linear"),
                     "cylinder-re200": ("cylinder-re200-d-over-dp-15", "cylinder-re200-9s",
                                       "cylinder-re200-blockage-10", "cylinder-re200-width-25",
                                       "cylinder-re200-blockage-10-d-over-dp-15",
                                       "cylinder-re200-blockage-10-d-over-dp-15-linear",
                                       "cylinder-re200-blockage-10-d-over-dp-25",
                                       "cylinder-re200-blockage-10-d-over-dp-30")}
#: the Re 20 case (20 D across, its scheme) at three D/dp, for its convergence in D/dp (D/20
#: is the case's run)
RE20_RESOLUTION = {10: "cylinder-re20-d-over-dp-10", 15: "cylinder-re20-d-over-dp-15",
                   20: "cylinder-re20"}
#: the Re 100 case (20 D across, its scheme, Verlet) at three D/dp, for its convergence in D/dp
#: (D/15 is the case's run; D/10 and D/20 are also rows of the speed table)
RE100_RESOLUTION = {10: "cylinder-re100-d-over-dp-10-verlet", 15: "cylinder-re100",
                    20: "cylinder-re100-d-over-dp-20-verlet"}
#: the DFG 2D-1 case (its scheme) at three D/dp, for its convergence in D/dp (D/20 is the
#: case's run)
DFG_RESOLUTION = {10: "dfg-2d-1-d-over-dp-10", 20: "dfg-2d-1", 40: "dfg-2d-1-d-over-dp-40"}
#: the DFG case's scheme with one thing changed (tests/test_validation_flow.py
#: DFG_SCHEME_VARIANTS), each at D/10 and D/20: the run's name is DFG_RESOLUTION's plus
#: "-" and the variant
DFG_VARIANTS = ("noshift", "dbc", "linear", "constant-volume")
#: the Re 200 case 10 D across at four D/dp, for its convergence at one width
RE200_RESOLUTION_10D = {15: "cylinder-re200-blockage-10-d-over-dp-15",
                        20: "cylinder-re200-blockage-10",
                        25: "cylinder-re200-blockage-10-d-over-dp-25",
                        30: "cylinder-re200-blockage-10-d-over-dp-30"}
#: the 10 D D/20 run repeated at later code than its record's (the D/25 and D/30 runs ran at
#: later code too): how much of the refinement steps is the code's or the realisation's
RE200_D20_10D_REPEAT = "cylinder-re200-blockage-10-repeat"
#: the 10 D D/20 run with the shifting coefficient A doubled (4): whether the scheme's damping,
#: which A = 4 cuts on a Taylor-Green vortex matched to the case, carries the Cl step to D/30
RE200_D20_10D_SHIFTING_4 = "cylinder-re200-blockage-10-shifting-4"
#: the Re 200 runs that differ only in the domain's width across the flow (20 D, 10 D, 25 D);
#: each is compared with the narrowest one, 10 D, whose shift from the others is largest
BLOCKAGE_RUNS = ("cylinder-re200", "cylinder-re200-blockage-10", "cylinder-re200-width-25")
#: How closely the corrected coefficients of two Re 200 widths must agree: a quarter of the
#: change the correction predicts between 5 % and 10 % blockage (about 2.3 % in St, 5 % in Cd
#: and Cl), set before the 10 % run was measured (tests/test_validation_flow.py)
BLOCKAGE_AGREEMENT = {"cd_mean": 0.01, "cl_amplitude": 0.01, "strouhal": 0.005}
#: every run of the blockage table, with the case whose bands it is held to
BLOCKAGE_TABLE = (("cylinder-re20", "cylinder-re20"), ("cylinder-re100", "cylinder-re100"),
                  ("cylinder-re200", "cylinder-re200"), ("cylinder-re200-9s", "cylinder-re200"),
                  ("cylinder-re200-blockage-10", "cylinder-re200"),
                  ("cylinder-re200-width-25", "cylinder-re200"))
RE100_REFERENCE = {"cd_mean": 1.355, "strouhal": 0.1675}  # band centres
#: the nearest published band for Re >= 1e4: subcritical, 3D turbulent wake
SUBCRITICAL_CD = (1.0, 1.2)
CURRENTS = ["current-re214", "current-re1e4", "current-re5e4", "current-re1e5"]
#: the 2D Table 3 runs, then the coarse 3D ones
CURRENT_RUNS = CURRENTS + [f"{c}-3d" for c in CURRENTS]
EXTREMES = ["c0-5U", "cfl-0.5", "cfl-1.0", "cfl-1.5", "re1e5-no-turbulence", "re1e5-sps",
            "cylinder-5-particles"]


def _num(value, fmt: str = ".3f") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return format(value, fmt)


def _nearest_band_mark(value, band) -> str:
    """A value against a band that is only the nearest published one, not its target."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    where = "inside" if band[0] <= value <= band[1] else "outside"
    return f"{value:.3f} ({where} {band[0]:g}–{band[1]:g})"


def _band_mark(value, band) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    ok = band[0] <= value <= band[1]
    shown = f"{value:.3f}"
    if not ok and band[0] <= float(shown) <= band[1]:
        shown = f"{value:.4f}"  # a miss that three decimals would round into the band
    return f"{shown} {'(in band)' if ok else '(MISSED)'}"


def scheme_label(summary: dict) -> str:
    """The kernel, h/dp and shifting a run used, and its wall type where it is not Adami's:
    the scheme matters as much as D/dp here."""
    fluid = summary["config"]["fluid"]
    kernel = {"cubic_spline": "cubic", "wendland_c2": "Wendland C2"}.get(fluid["kernel"],
                                                                         fluid["kernel"])
    label = f"{kernel}, h = {fluid['h_factor']:g} dp, shifting {fluid['shifting']}"
    if any(body.get("two_sided") for body in summary["config"].get("bodies", {}).values()):
        label += ", two-sided body"
    walls = summary["config"].get("walls", {})
    if walls.get("type", "adami") != "adami":
        label += f", {walls['type'].upper()} walls"
    if walls.get("no_slip_velocity", "adami") != "adami":
        label += f", {walls['no_slip_velocity']} no-slip velocity"
    if walls.get("constant_volume"):
        label += ", constant wall volume"
    return label


def wall_time(summary: dict) -> str:
    """The run's wall time, saying which part of the steps it covers when it was resumed and,
    where its summary has it, the loop time of all its legs."""
    wall = f"{summary['wall_time_s']:.0f} s"
    steps = summary.get("steps")
    if steps is not None and summary.get("steps_this_run", steps) < steps:
        total = summary.get("loop_time_total_s")
        every = (f"; {total:.0f} s of loop time in all" if total is not None
                 and total > summary.get("loop_time_s", total) else "")
        wall += (f" (resumed: the last {summary['steps_this_run']} of {summary['steps']} "
                 f"steps{every})")
    return wall


def dp_per_d(summary: dict) -> float:
    cfg = summary["config"]
    diameter = next(iter(cfg["bodies"].values()))["diameter"]
    return diameter / cfg["fluid"]["dp"]


def poiseuille_section(lines: list[str], load, missing, rev, pct) -> None:
    lines += ["## Start-up Poiseuille flow (Morris et al. 1997), 2D", "",
              "Relative L2 error of the velocity profile against the series solution at t = "
              "0.1, 0.5 and 1.0 L²/ν (target: below 2 % at each).", "",
              "| run | L/dp | errors at t = 0.1, 0.5, 1.0 L²/ν | steps | wall time | commit |",
              "|---|---|---|---|---|---|"]
    s = load("poiseuille-2d")
    if s is None:
        lines += [missing("poiseuille-2d"), ""]
        return
    m = s["metrics"]
    width = s["config"]["geometry"]["tank_size"][-1]
    errors = ", ".join(pct(e) for e in m["profile_l2_error_rel"])
    lines += [f"| poiseuille-2d | {width / s['config']['fluid']['dp']:.0f} | {errors} | "
              f"{s['steps']} | {s['wall_time_s']:.0f} s | {rev(s)} |", ""]


def dfg_section(lines: list[str], load, missing, rev, pct, runs: Path | None = None) -> None:
    lines += ["## DFG 2D-1 channel (Schäfer & Turek 1996), Re = 20", "",
              "cD = 2F_D/(ρŪ²D) against 5.58 (target: within 3 %); cL for reference "
              "(0.0104–0.0110).", "",
              "A `-cubic` row is the same run with the first scheme (cubic spline, h = 1.3 dp, "
              "no shifting), a `-noshift` row the case's scheme without its shifting, a `-dbc` "
              "row the case's scheme with DBC walls (the wall particles' own velocity, zero, "
              "in the viscous term) instead of Adami's, a `-linear` row the case's scheme with "
              "the linear no-slip velocity (`walls.no_slip_velocity = 'linear'`: Adami's "
              "mirrored velocity scaled by each wall particle's depth over the fluid mean's "
              "distance from the surface), a `-constant-volume` row the case's scheme with "
              "`walls.constant_volume` (each boundary particle's mass follows its extrapolated "
              "density, so that its volume stays dp²). cD's "
              "pressure and viscous parts are over the same window (the pressure force's share "
              "of the mean drag, `coupling.flow_report.drag_parts`).", "",
              "| run | D/dp | scheme | cD | error | pressure part | viscous part | cL mean | "
              "cL rms (noise) | mass-flux imbalance | wall time | commit |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    optional = tuple(f"{DFG_RESOLUTION[per_d]}-{variant}" for variant in DFG_VARIANTS
                     for per_d in (10, 20))
    for run in (DFG_RESOLUTION[20], f"{DFG_RESOLUTION[20]}-cubic", DFG_RESOLUTION[10],
                f"{DFG_RESOLUTION[10]}-cubic", DFG_RESOLUTION[40], *optional):
        s = load(run)
        if s is None:
            if run not in optional:
                lines.append(missing(run))
            continue
        b = s["metrics"]["bodies"]["cylinder"]
        flux = s["metrics"].get("mass_flux", {})
        parts = drag_parts(s, runs / run) if runs is not None else (math.nan, math.nan)
        lines.append(
            f"| {run} | {dp_per_d(s):.0f} | {scheme_label(s)} | {b['cd_mean']:.3f} | "
            f"{pct((b['cd_mean'] - 5.58) / 5.58)} | {_num(parts[0], '.4f')} | "
            f"{_num(parts[1], '.4f')} | {b['cl_mean']:.4f} | {b['cl_rms']:.3f} | "
            f"{pct(flux.get('imbalance_rel'))} | {wall_time(s)} | {rev(s)} |")
    lines.append("")
    dfg_convergence(lines, load, pct, runs)


def drag_parts(summary: dict, run_dir: Path) -> tuple[float, float]:
    """The mean Cd of a one-body run split into its pressure and viscous parts over the
    analysis window: Cd · mean(Fx_pressure) / mean(Fx) and the rest, from the run's forces
    CSV (NaN, NaN where the CSV or its pressure column is missing)."""
    name = next(iter(summary["metrics"]["bodies"]))
    b = summary["metrics"]["bodies"][name]
    path = run_dir / f"forces_{name}.csv"
    if not path.exists():
        return math.nan, math.nan
    data = np.genfromtxt(path, delimiter=",", names=True)
    if "Fx_pressure" not in data.dtype.names:
        return math.nan, math.nan
    t0, t1 = b["analysis_window_s"]
    window = (data["t"] >= t0) & (data["t"] <= t1)
    pressure = b["cd_mean"] * data["Fx_pressure"][window].mean() / data["Fx"][window].mean()
    return pressure, b["cd_mean"] - pressure


#: the DFG finite-element reference (coupling.fem_reference), kept with the runs
DFG_FEM_REFERENCE = "dfg-2d-1-fem"
#: the DFG runs whose parts and wall pressure are set against the reference, coarse to fine
DFG_REFERENCE_RUNS = (DFG_RESOLUTION[10], DFG_RESOLUTION[20], DFG_RESOLUTION[40],
                      *(f"{DFG_RESOLUTION[per_d]}-{variant}"
                        for variant in ("rerun", "linear", "constant-volume")
                        for per_d in (10, 20)))


def dfg_wall_pressure(summary: dict, run_dir: Path, reference: dict) -> dict | None:
    """An SPH run's boundary-particle pressure on the cylinder against the finite-element
    reference's wall pressure (None without the run's body-surface file).

    The SPH pressure (the Adami extrapolation, on the particles dp/2 inside the surface,
    averaged over the frames in the analysis window) is made kinematic (/ρ0) and shifted by
    its mean difference from the reference, since a weakly compressible run's pressure level
    is its own. Returns the angles from the rear stagnation point (sorted), both pressures
    there, each one's front-back difference p(π) - p(0) (free of the level), and the
    front stagnation deficit (reference - SPH at π) over the reference's p(π)."""
    from coupling.fem_reference import wall_pressure_at
    from coupling.flow_monitors import read_surface_frames

    path = run_dir / "body_surface_cylinder.h5"
    if not path.exists():
        return None
    static, frames = read_surface_frames(path)
    t0, t1 = summary["metrics"]["bodies"]["cylinder"]["analysis_window_s"]
    inside = [f for f in frames if t0 - 1e-6 <= f["time"] <= t1 + 1e-6]
    if not inside:
        return None
    center = np.asarray(summary["config"]["bodies"]["cylinder"]["center"], dtype=float)
    rel = inside[-1]["surface_position"] - center
    angle = np.mod(np.arctan2(rel[:, 1], rel[:, 0]), 2.0 * math.pi)
    order = np.argsort(angle)
    angle = angle[order]
    sph = np.mean([f["pressure"] for f in inside], axis=0)[order] / summary["config"][
        "fluid"]["rho0"]
    exact = wall_pressure_at(reference, angle)
    sph = sph - np.mean(sph - exact)

    def at(values, where):
        return float(np.interp(where, angle, values, period=2.0 * math.pi))

    front = wall_pressure_at(reference, np.array([math.pi]))[0]
    return {"angle": angle, "sph": sph, "reference": exact,
            "delta_p_sph": at(sph, math.pi) - at(sph, 0.0),
            "delta_p_reference": float(front - wall_pressure_at(reference, np.array([0.0]))[0]),
            "front_deficit_rel": float((front - at(sph, math.pi)) / front)}


def dfg_reference_section(lines: list[str], load, rev, pct, runs: Path, images: Path) -> None:
    """The SPH's pressure and viscous parts of cD and its wall pressure against the
    finite-element reference (DFG_FEM_REFERENCE), with a plot of the wall pressures."""
    reference = load(DFG_FEM_REFERENCE)
    if reference is None:
        lines += ["The finite-element reference `dfg-2d-1-fem` is not computed yet "
                  "(`python -m coupling.fem_reference`).", ""]
        return
    from coupling.fem_reference import finest

    rows = reference["rows"]
    fine = finest(reference)
    levels = ", ".join(f"D/{r['diameter_over_body_size']:.0f}" for r in rows)
    lines += [
        "### Against a finite-element reference: the split of cD", "",
        "Schäfer & Turek publish cD, not its split. `dfg-2d-1-fem` (`python -m "
        "coupling.fem_reference`; `structure.flow_reference`) solves the same steady flow "
        f"with Taylor-Hood P2-P1 elements on curved triangles, {levels} on the cylinder "
        f"({rows[0]['cells']:,} to {fine['cells']:,} cells). Its finest mesh gives cD "
        f"{fine['cd']:.6f} (the surface integral {fine['cd_surface']:.6f}), cL "
        f"{fine['cl']:.6f} and Δp {fine['delta_p']:.5f} m²/s², inside the published bounds "
        "(5.57–5.59, 0.0104–0.0110, 0.1172–0.1176), and the split pressure "
        f"{fine['cd_pressure']:.4f} + viscous {fine['cd_viscous']:.4f} (the coarsest mesh: "
        f"{rows[0]['cd_pressure']:.4f} + {rows[0]['cd_viscous']:.4f}). Commit {rev(reference)}.",
        "",
        "Each SPH run's parts against it, and its boundary particles' pressure (window mean, "
        "/ρ0, shifted to the reference's mean level on the wall) against the reference's "
        "wall pressure: the front-back difference Δp = p(front) − p(rear), which needs no "
        "shift, and the front stagnation pressure's deficit. The last column adds to cD the "
        "part of the force that the background pressure makes (`cd_background`, "
        "`fluid.forces.BodyForces.background_force`): cD is taken from gauge pressures, but "
        "the fluid feels full ones, and where its particles sit unevenly around the body the "
        "background's discrete pair sum does not vanish; the sum is the force the fluid's "
        "momentum exchanges with the body (runs from before it was recorded show –).", "",
        "| run | D/dp | pressure part | error | viscous part | error | Δp (reference "
        f"{fine['delta_p']:.4f}) | front stagnation deficit | cD + background part | commit |",
        "|---|---|---|---|---|---|---|---|---|---|"]
    curves = []
    for run in DFG_REFERENCE_RUNS:
        s = load(run)
        if s is None:
            continue
        pressure, viscous = drag_parts(s, runs / run)
        wall = dfg_wall_pressure(s, runs / run, reference)
        if wall is not None and run in DFG_RESOLUTION.values():
            curves.append((run, dp_per_d(s), wall))
        lines.append(
            f"| {run} | {dp_per_d(s):.0f} | {_num(pressure, '.4f')} | "
            f"{pct((pressure - fine['cd_pressure']) / fine['cd_pressure'])} | "
            f"{_num(viscous, '.4f')} | {pct((viscous - fine['cd_viscous']) / fine['cd_viscous'])}"
            f" | {_num(wall and wall['delta_p_sph'], '.4f')} | "
            f"{pct(wall and wall['front_deficit_rel'])} | {_with_background(s, fine['cd'], pct)}"
            f" | {rev(s)} |")
    lines.append("")
    if curves:
        plot_dfg_wall_pressure(curves, reference, images)
        lines += ["![DFG wall pressure](img/dfg_wall_pressure.png)", ""]


#: The DFG case at D/10 and D/20 with other background pressures (``-pb-<Pa>``), beside the
#: repeats of the case's 200 Pa that record cd_background
DFG_BACKGROUND_RUNS = tuple(
    f"{DFG_RESOLUTION[per_d]}-{variant}" for per_d in (10, 20)
    for variant in ("pb-0", "pb-50", "pb-100", "rerun", "pb-400"))


def dfg_background_section(lines: list[str], load, rev, pct, runs: Path) -> None:
    """cD, its background part and its split against the background pressure P_b."""
    rows = [(run, s) for run in DFG_BACKGROUND_RUNS if (s := load(run)) is not None]
    if not rows:
        return
    lines += [
        "### The background pressure's bias", "",
        "The case at D/10 and D/20 with its background pressure (200 Pa, 10 × ½ρŪ²) changed "
        "(`--set fluid.background_pressure=P`). cd_background grows with P_b and the gauge cD "
        "falls; the exchanged force (cD + background part) stays near the drag without P_b "
        "up to 100 Pa at D/10 and rises above it beyond: the nearer of the two, but not the "
        "drag without the background pressure either. Errors against 5.58; the "
        "pressure and viscous parts against the finite-element reference above; the "
        "open-boundary mass-flux imbalance (target 2 %) shows the price of a low P_b.", "",
        "| run | D/dp | P_b (Pa) | cD | error | cd_background | cD + background | error | "
        "pressure part | viscous part | mass-flux imbalance | wall time | commit |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for run, s in rows:
        b = s["metrics"]["bodies"]["cylinder"]
        pressure, viscous = drag_parts(s, runs / run)
        background, total = background_and_total(b)
        lines.append(
            f"| {run} | {dp_per_d(s):.0f} | {s['config']['fluid']['background_pressure']:g} | "
            f"{b['cd_mean']:.4f} | {pct((b['cd_mean'] - 5.58) / 5.58)} | "
            f"{_num(background, '+.4f')} | {_num(total, '.4f')} | "
            f"{pct(total and (total - 5.58) / 5.58)} | {_num(pressure, '.4f')} | "
            f"{_num(viscous, '.4f')} | {pct(s['metrics']['mass_flux']['imbalance_rel'])} | "
            f"{wall_time(s)} | {rev(s)} |")
    lines.append("")


def background_and_total(body: dict) -> tuple[float | None, float | None]:
    """(cd_background, cd_mean + cd_background) of a body's metrics; (None, None) without
    a recorded background part."""
    background = body.get("cd_background")
    return background, (body["cd_mean"] + background if background is not None else None)


def _with_background(summary: dict, reference_cd: float, pct) -> str:
    """'cD + cd_background (error against the reference)', or '–' for a run without it."""
    _, total = background_and_total(summary["metrics"]["bodies"]["cylinder"])
    if total is None:
        return "–"
    return f"{total:.4f} ({pct((total - reference_cd) / reference_cd)})"


def plot_dfg_wall_pressure(curves: list[tuple[str, float, dict]], reference: dict,
                           images: Path) -> None:
    """The SPH runs' wall pressure against the reference's, around the cylinder."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = reference["wall_pressure"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.plot(table["angle_deg"], table["pressure"], "k-", lw=2,
            label="finite elements (P2-P1, finest mesh)")
    for run, per_d, wall in curves:
        ax.plot(np.degrees(wall["angle"]), wall["sph"], ".-", ms=3, lw=0.8,
                label=f"SPH D/{per_d:.0f} ({run})")
    ax.set_xlabel("angle from the rear stagnation point (degrees)")
    ax.set_ylabel("wall pressure / ρ (m²/s², shifted to the reference's mean)")
    ax.set_xlim(0, 360)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("DFG 2D-1: pressure on the cylinder, window mean")
    fig.tight_layout()
    images.mkdir(parents=True, exist_ok=True)
    fig.savefig(images / "dfg_wall_pressure.png", dpi=110)
    plt.close(fig)


def _series_text(values: list[float]) -> str:
    """'a, b, c (steps +x and +y, ratio r)' for three values at a constant refinement."""
    steps = [b - a for a, b in zip(values[:-1], values[1:], strict=True)]
    ratio = steps[1] / steps[0] if steps[0] != 0 else math.nan
    return (f"{', '.join(f'{v:.4f}' for v in values)} (steps {steps[0]:+.4f} and "
            f"{steps[1]:+.4f}, ratio {ratio:.2f})")


def dfg_convergence(lines: list[str], load, pct, runs_dir: Path | None = None) -> None:
    """The case's cD at D/10, D/20 and D/40 (DFG_RESOLUTION): each refinement's step, their
    ratio and, where the steps shrink monotonically, the Richardson limit; with ``runs_dir``,
    also the pressure and viscous parts of cD at each (:func:`drag_parts`)."""
    runs = {per_d: load(name) for per_d, name in DFG_RESOLUTION.items()}
    if any(s is None or s.get("status") != "completed" for s in runs.values()):
        return
    coarse, medium, fine = (runs[k]["metrics"]["bodies"]["cylinder"]["cd_mean"]
                            for k in sorted(runs))
    fit = richardson_extrapolation(coarse, medium, fine)
    text = (f"Convergence in D/dp, the case's scheme (D/10, D/20, D/40): cD {coarse:.4f}, "
            f"{medium:.4f}, {fine:.4f}; the steps {medium - coarse:+.4f} and "
            f"{fine - medium:+.4f}, their ratio {fit['step_ratio']:.3f} (a first-order "
            "error's is 0.5, a second-order one's 0.25; the test asks its size to be at most "
            "0.5, and D/40 to be nearer 5.58 than D/20). ")
    if math.isfinite(fit["limit"]):
        text += (f"Observed order {fit['order']:.2f}; the Richardson limit is "
                 f"{fit['limit']:.3f}, {pct((fit['limit'] - 5.58) / 5.58)} from 5.58.")
    elif (fine - medium) * (medium - coarse) < 0:
        text += "The steps change sign, so there is no extrapolated limit."
    else:
        text += "The steps do not shrink, so there is no extrapolated limit."
    if runs_dir is not None:
        parts = [drag_parts(runs[k], runs_dir / DFG_RESOLUTION[k]) for k in sorted(runs)]
        if all(math.isfinite(p) for p, _ in parts):
            text += (" Over the same window, cD's pressure part is "
                     f"{_series_text([p for p, _ in parts])} and its viscous part "
                     f"{_series_text([v for _, v in parts])}.")
    lines += [text, ""]


def cylinder_section(lines: list[str], load, missing, rev, pct, runs: Path) -> None:
    lines += ["## 2D cylinder in a uniform current", "",
              "Domain periodic across the flow; β = D/H is the blockage of its width H (not "
              "corrected in this table; the blockage table below measures and corrects it); "
              "published bands from ../shared/references (Re 20: Cd 2.00–2.22; Re 100: Cd "
              "1.33–1.38, Cl amplitude 0.25–0.34, St 0.160–0.175; Re 200: Cd 1.17–1.40, Cl "
              "amplitude 0.50–0.75, St 0.19–0.20).", "",
              "Each case's run first, then the case at another D/dp (`-d-over-dp-N`), at another "
              "width (`-blockage-10`: 10 D across; `-width-25`: 25 D), or both, or its run "
              "continued to a later end with a longer window (`-Ns`: to N s); a `-cubic` row "
              "is the same case with the first scheme "
              "(cubic spline, h = 1.3 dp, no shifting), kept for comparison.", "",
              "St is the lift spectrum's peak; the column after it checks it with the lift's "
              "mean crossings over the same window: St from the mean period ± its standard "
              "error (from the cycle-to-cycle spread of the periods) and, in brackets, the "
              "number of whole cycles it rests on.", "",
              "| run | D/dp | β | scheme | integrator | mean Cd | Cl amplitude | Cl rms | St | "
              "St from crossings | window (s) | wall time | commit |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for case in ("cylinder-re20", "cylinder-re100", "cylinder-re200"):
        for run in (case, *CASE_VARIANT_RUNS.get(case, ()),
                    FIRST_SCHEME_RUNS.get(case, f"{case}-cubic")):
            s = load(run)
            if s is None or s.get("status") != "completed":
                if run == case:
                    lines.append(missing(run))
                continue
            _cylinder_row(lines, run, s, BANDS[case], rev, runs)
    lines.append("")
    blockage_section(lines, load, rev)
    resolution_section(lines, load, rev, runs)


def background_section(lines: list[str], load, runs: Path) -> None:
    """The background part of the body force at each recorded run's last state, from the
    runs' ``checkpoint_forces.json`` (``python -m coupling.momentum_balance RUN --write``)."""
    from coupling.momentum_balance import CHECKPOINT_FORCES_NAME

    records = sorted(path.parent.name for path in runs.glob(f"*/{CHECKPOINT_FORCES_NAME}"))
    if not records:
        return
    lines += [
        "### The background pressure's part of the body force", "",
        "cd_mean is taken from gauge pressures P − P_b, but the fluid feels full ones, and "
        "where its particles sit unevenly around the body the background pressure's discrete "
        "pair sum does not vanish (`fluid.forces.BodyForces.background_force`). Runs recorded "
        "since it was added carry its window mean, `cd_background`; for older runs it is "
        "evaluated here at the run's last state, from its checkpoint (`python -m "
        "coupling.momentum_balance RUN --no-box --write`), beside the gauge Cd at that state "
        "and the window's cd_mean. One state of a shedding flow is one sample of a "
        "fluctuating value; the DFG rows are steady.", "",
        "| run | D/dp | P_b / ½ρU² | t (s) | Cd at t | background part at t | share | "
        "cd_mean (window) | cd_background (window) | recorded at |",
        "|---|---|---|---|---|---|---|---|---|---|"]
    for run in records:
        s = load(run)
        if s is None:
            continue
        record = json.loads((runs / run / CHECKPOINT_FORCES_NAME).read_text())
        state = record["bodies"]["cylinder"]
        b = s["metrics"]["bodies"]["cylinder"]
        fluid = s["config"]["fluid"]
        dynamic = 0.5 * fluid["rho0"] * b["reference_speed_m_s"] ** 2
        revision = record["provenance"]["git_revision"][:7] + (
            "+dirty" if record["provenance"]["git_dirty"] else "")
        lines.append(
            f"| {run} | {dp_per_d(s):.0f} | {fluid['background_pressure'] / dynamic:.2f} | "
            f"{state['time_s']:.3f} | {state['cd']:.4f} | {state['cd_background']:+.4f} | "
            f"{state['cd_background'] / state['cd']:+.1%} | {b['cd_mean']:.4f} | "
            f"{_num(b.get('cd_background'), '+.4f')} | {revision} |")
    lines.append("")


#: The Re 100 case (D/15) repeated with cd_background recorded, and with its background
#: pressure halved, beside its recorded run
RE100_BACKGROUND_RUNS = ("cylinder-re100", "cylinder-re100-rerun", "cylinder-re100-pb-750")


def re100_background_section(lines: list[str], load, rev, pct) -> None:
    """The Re 100 case's coefficients against its background pressure P_b."""
    rows = [(run, s) for run in RE100_BACKGROUND_RUNS[1:] if (s := load(run)) is not None]
    if not rows:
        return
    band = BANDS["cylinder-re100"]
    lines += [
        "### Re 100 with the background pressure halved", "",
        "The case (D/15, 20 D across) repeated at its P_b = 1500 Pa (3 ½ρU²) with cd_background "
        "recorded, and with P_b = 750 Pa (`--set fluid.background_pressure=750`), beside its "
        "recorded run. cd_mean is the gauge force's, Cd + background the force the fluid "
        "exchanges with the body (`cd_background_from`: `forces`, the every-step window mean; "
        "`surface_frames`, the mean over the body-surface frames in the window). Bands: Cd "
        f"{band['cd_mean'][0]}–{band['cd_mean'][1]}, Cl amplitude {band['cl_amplitude'][0]}–"
        f"{band['cl_amplitude'][1]}, St {band['strouhal'][0]}–{band['strouhal'][1]}.", "",
        "| run | P_b (Pa) | mean Cd | cd_background | from | Cd + background | Cl amplitude | "
        "St | fluid mass change | wall time | commit |",
        "|---|---|---|---|---|---|---|---|---|---|---|"]
    record = load(RE100_BACKGROUND_RUNS[0])
    for run, s in ([(RE100_BACKGROUND_RUNS[0], record)] if record else []) + rows:
        b = s["metrics"]["bodies"]["cylinder"]
        background, total = background_and_total(b)
        lines.append(
            f"| {run} | {s['config']['fluid']['background_pressure']:g} | "
            f"{_band_mark(b['cd_mean'], band['cd_mean'])} | {_num(background, '+.4f')} | "
            f"{b.get('cd_background_from', '–') if background is not None else '–'} | "
            f"{_num(total, '.4f')} | {_band_mark(b['cl_amplitude'], band['cl_amplitude'])} | "
            f"{_band_mark(b['strouhal'], band['strouhal'])} | "
            f"{_num(s['metrics'].get('mass_change_rel'), '+.2%')} | {wall_time(s)} | "
            f"{rev(s)} |")
    lines.append("")


def summary_blockage(summary: dict) -> float:
    """:func:`coupling.flow_monitors.cross_flow_blockage` of a recorded run's config
    (ValueError naming the case where the correction does not apply)."""
    try:
        return cross_flow_blockage(config_from_table(summary["config"]))
    except ValueError as exc:
        raise ValueError(f"{summary['case']}: {exc}") from None


def _blockage_cell(summary: dict) -> str:
    try:
        return f"{summary_blockage(summary):.0%}"
    except ValueError:
        return "–"


def _finite(value) -> float:
    """A summary value as a float: JSON stores nan as null."""
    return math.nan if value is None else float(value)


def corrected_coefficients(summary: dict) -> dict[str, float]:
    """:func:`coupling.force_analysis.blockage_corrected` of a run's cylinder, all three
    coefficients (a summary stores only the St it confirms), from the run's own coefficients
    (ValueError where the correction does not apply)."""
    b = next(iter(summary["metrics"]["bodies"].values()))
    blockage = summary_blockage(summary)
    return blockage_corrected(_finite(b.get("cd_mean")), _finite(b.get("cl_amplitude")),
                              _finite(b.get("strouhal")), blockage)


def blockage_section(lines: list[str], load, rev) -> None:
    """The cylinder runs corrected to an unconfined stream, with Re 200 at three widths."""
    runs = [(name, case, load(name)) for name, case in BLOCKAGE_TABLE]
    runs = [(name, case, s) for name, case, s in runs if s is not None]
    if not runs:
        return
    keys = ("cd_mean", "cl_amplitude", "strouhal")
    lines += ["### Blockage", "",
              "The references are for an unbounded stream; the cases are periodic across the "
              "flow, 20 D wide (β = D/H = 5 %); `cylinder-re200-blockage-10` is the Re 200 "
              "case 10 D wide (10 %) and `cylinder-re200-width-25` 25 D wide (4 %). Corrected "
              "(`metrics.bodies.<body>.blockage_corrected`, "
              "`coupling.force_analysis.blockage_corrected`): U_c = U (1 + ε), ε = (π²/12) β² + "
              "Cd β/4 (solid and wake blockage from potential-flow images); St scales with U/U_c, "
              "Cl with (U/U_c)², and Cd with (U/U_c)² after the wake images' push (π²/12) β² Cd "
              "is taken off. Where the correction holds, the Re 200 widths agree once "
              "corrected: the rows after them give the corrected 10 % run over each wider one, "
              "against the targets (tests/test_validation_flow.py tests all three at 5 % and "
              "St at 4 %; the 4 % row's Cd and Cl are shown, not tested). Only St's held (10 % "
              "over 5 %; over 4 % it misses by 0.8 %, about 2.6 standard errors of the "
              "difference of two four-cycle windows' St), so "
              "only the corrected St is compared with its band (and stored in summary.json); "
              "the corrected Cd and Cl are shown for the record. Re 20 is steady: its Cl and St "
              "are not shown. The last "
              "row is a line through the Re 200 widths' measured values, read at β = 0: no "
              "correction model, but it neglects every term beyond the first in β.",
              "",
              "| run | β | ε | window (s) | mean Cd | corrected | Cl amplitude | corrected | St | "
              "corrected | commit |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    measured = {}
    for name, case, s in runs:
        b = next(iter(s["metrics"]["bodies"].values()))
        try:
            c = corrected_coefficients(s)
        except ValueError as exc:
            lines.append(f"| {name} | – ({exc}) |" + " |" * 9)
            continue
        cells = []
        for k in keys:
            if k not in BANDS[case]:
                cells.append("– | –")
                continue
            # Only St's correction holds (the agreement row), so only St meets its band here.
            shown = (_band_mark(c[k], BANDS[case][k]) if k == "strouhal"
                     else f"{_num(c[k], '.4f')} (not held to the band)")
            cells.append(f"{_num(_finite(b.get(k)), '.4f')} | {shown}")
        lines.append(f"| {name} | {c['blockage']:.3f} | {c['epsilon']:.4f} | "
                     f"{b['analysis_window_s']} | {' | '.join(cells)} | {rev(s)} |")
        if name in BLOCKAGE_RUNS:
            measured[name] = (c["blockage"], {k: _finite(b.get(k)) for k in keys}, c)
    if len(measured) >= 2:
        by_width = sorted(measured.values(), key=lambda m: m[0])
        beta_n, narrow, c_n = by_width[-1]
        for beta_w, wide, c_w in by_width[:-1]:
            cells = []
            for k in keys:
                change = c_n[k] / c_w[k] - 1.0
                mark = "holds" if abs(change) <= BLOCKAGE_AGREEMENT[k] else "MISSED"
                cells.append(f"{change * 100:+.1f} % (raw {(narrow[k] / wide[k] - 1) * 100:+.1f} %)"
                             f" | {mark}: ±{BLOCKAGE_AGREEMENT[k] * 100:g} %")
            lines.append(f"| Re 200, corrected {beta_n:.0%} over {beta_w:.0%} | – | – | – | "
                         f"{' | '.join(cells)} | – |")
        betas = np.array([m[0] for m in by_width])
        cells = " | ".join(
            f"{_num(float(np.polyfit(betas, [m[1][k] for m in by_width], 1)[1]), '.4f')} | –"
            for k in keys)
        lines.append(f"| Re 200, a line through the {len(by_width)} widths (least squares), at "
                     f"β = 0 | 0 | – | – | {cells} | – |")
    lines.append("")


_LABELS = {"cd_mean": "mean Cd", "cl_amplitude": "Cl amplitude", "strouhal": "St"}


def convergence_table(lines: list[str], load, rev, runs_dir: Path,
                      names: dict[int, str], steady: bool = False) -> dict[int, dict[str, float]]:
    """One run per D/dp (``names``), completed ones only, as table rows with each
    refinement's change in brackets; returns their values by D/dp (empty, and no table,
    below two runs). A ``steady`` flow's table holds the mean Cd only (its lift and St are
    noise)."""
    runs = {per_d: load(name) for per_d, name in names.items()}
    runs = {per_d: s for per_d, s in runs.items()
            if s is not None and s.get("status") == "completed"}
    if len(runs) < 2:
        return {}
    keys = ["cd_mean"] if steady else list(_LABELS)
    header = ["D/dp", "particles", *(_LABELS[k] for k in keys),
              *(() if steady else ("St from crossings (cycles)", "corrected St")),
              "wall time", "commit"]
    lines += [f"| {' | '.join(header)} |", "|" + "---|" * len(header)]
    previous = None
    by_per_d = {}
    for per_d in sorted(runs):
        s = runs[per_d]
        b = next(iter(s["metrics"]["bodies"].values()))
        values = by_per_d[per_d] = {k: _finite(b.get(k)) for k in keys}
        cells = []
        for k in keys:
            cell = _num(values[k], ".4f")
            step = math.nan if previous is None else values[k] - previous[k]
            if math.isfinite(step):
                cell += f" ({step:+.4f})"
            cells.append(cell)
        if not steady:
            cells += [crossing_cell(s, runs_dir / names[per_d]),
                      _num(corrected_coefficients(s)["strouhal"], ".4f")]
        lines.append(f"| {dp_per_d(s):.0f} | {s['particles']['total']:,} | {' | '.join(cells)} | "
                     f"{wall_time(s)} | {rev(s)} |")
        previous = values
    return by_per_d


_COUNT_WORDS = {2: "two", 3: "three", 4: "four"}


def resolution_section(lines: list[str], load, rev, runs_dir: Path) -> None:
    """Re 20 and Re 100 at the case's width and Re 200 at one width (10 D), each at the D/dp
    recorded (three, or four for Re 200 once its D/30 is): each refinement's change, and the
    Re 200 case's values scaled by the ratio of the finest 10 D run to the 10 D D/20 run (what
    the case would give at that D/dp, if the ratios carry across widths)."""
    intro = ("Each row after the first gives, in brackets, the change from the row above. St "
             "is uncorrected; the corrected St uses the blockage correction of the table "
             "above.")
    table: list[str] = []
    cd = convergence_table(table, load, rev, runs_dir, RE20_RESOLUTION, steady=True)
    if cd:
        lines += ["### Re 20: convergence in D/dp at the case's width", "",
                  "The case (20 D across, β = 5 %, steady) at three D/dp, the same scheme and "
                  "window. The tests (tests/test_validation_flow.py) ask the D/15–D/20 change "
                  "in Cd to be at most 0.5 times the D/10–D/15 one and under a quarter of the "
                  "band's width (0.055), and D/10 and D/15 to be inside the band (2.00–2.22), "
                  "as D/20 is. Each row after the first gives, in brackets, the change from the "
                  "row above.", "", *table]
        finest, below = sorted(cd)[-1], sorted(cd)[-2]
        limit = first_order_limit(cd[below]["cd_mean"], cd[finest]["cd_mean"], below, finest)
        lines += ["", f"If the error is of first order in dp, D/{below} and D/{finest} point to "
                  f"Cd {_band_mark(limit, BANDS['cylinder-re20']['cd_mean'])} when converged "
                  "(Richardson extrapolation with the order taken as 1; no test checks this "
                  "limit).", ""]
    table = []
    if convergence_table(table, load, rev, runs_dir, RE100_RESOLUTION):
        lines += ["### Re 100: convergence in D/dp at the case's width", "",
                  "The case (20 D across, β = 5 %) at three D/dp, the same scheme, integrator "
                  "and window. The tests (tests/test_validation_flow.py) ask the D/15–D/20 "
                  "change to be at most 0.5 times the D/10–D/15 one (a first-order error's "
                  "shrinking over these steps) and under a quarter of the band's width (Cd "
                  "0.0125, Cl amplitude 0.0225, St 0.00375), and D/20 to be inside the bands "
                  f"(Cd 1.33–1.38, Cl amplitude 0.25–0.34, St 0.160–0.175). {intro}", "",
                  *table, ""]
    table = []
    by_per_d = convergence_table(table, load, rev, runs_dir, RE200_RESOLUTION_10D)
    if not by_per_d:
        return
    lines += ["### Re 200: convergence in D/dp at one width", "",
              "The case 10 D across (β = 10 %, so that D/25 fits in about 1.8 h; the case's "
              "20 D at D/25 would take about 3.5 h; D/30 at 10 D takes about 3.1–3.5 h) at "
              f"{_COUNT_WORDS.get(len(by_per_d), len(by_per_d))} D/dp, the same scheme and "
              "window. The tests ask the D/20–D/25 change to be at most 0.6 times the "
              "D/15–D/20 one"
              + (", the D/25–D/30 change at most 2/3 of the D/20–D/25 one (each a first-order "
                 "error's shrinking)," if 30 in by_per_d else "")
              + (" and the last two changes" if 30 in by_per_d else " and the last change")
              + " under a quarter of the band's width (Cd 0.0575, Cl "
              f"amplitude 0.0625, St 0.0025). {intro}", "", *table]
    case = load("cylinder-re200")
    finest = sorted(by_per_d)[-1]
    if case is not None and finest > 20 and 20 in by_per_d:
        measured = case["metrics"]["bodies"]["cylinder"]
        scaled = []
        for k in _LABELS:
            ratio = by_per_d[finest][k] / by_per_d[20][k]
            value = _finite(measured.get(k)) * ratio
            scaled.append(f"{_LABELS[k]} {_finite(measured.get(k)):.4f} × {ratio:.4f} = "
                          f"{_band_mark(value, BANDS['cylinder-re200'][k])}")
        check = "the St ratio of D/15 over D/20 is tested across the widths"
        coarse = load("cylinder-re200-d-over-dp-15")
        if 15 in by_per_d and coarse is not None:
            at_20d = (_finite(coarse["metrics"]["bodies"]["cylinder"].get("strouhal"))
                      / _finite(measured.get("strouhal")))
            check = (f"its one check, the spectral St ratio of D/15 over D/20, is "
                     f"{by_per_d[15]['strouhal'] / by_per_d[20]['strouhal']:.4f} at 10 D and "
                     f"{at_20d:.4f} at 20 D, tested to agree within 0.5 %; the crossings' "
                     f"ratios follow from the tables above")
        lines += ["", f"Scaled by the 10 D runs' D/{finest} over D/20 ratios, the case (20 D, "
                  f"D/20) would read: {'; '.join(scaled)}, if the ratios carry over to 20 D "
                  f"(not measured at D/{finest}; {check}). Bands: Cd 1.17–1.40, Cl amplitude "
                  f"0.50–0.75, St 0.19–0.20."]
    repeat_line(lines, load, rev, by_per_d)
    shifting_line(lines, load, rev, by_per_d)
    lines.append("")


def repeat_tolerance(key: str, record: float, finest: float) -> float:
    """How far the D/20 repeat may move ``key`` from its record: a quarter of the recorded
    D/20-D/30 change (``finest`` is the D/30 value), or for St, whose change is within the
    windows' sampling, a quarter of its band."""
    if key == "strouhal":
        band = BANDS["cylinder-re200"][key]
        return (band[1] - band[0]) / 4
    return abs(finest - record) / 4


def _d20_change_cells(run: dict, by_per_d: dict[int, dict[str, float]], cell) -> list[str]:
    """'label value (cell)' per coefficient of a 10 D D/20 variant ``run``, ``cell(key, value,
    change from the D/20 row)`` giving the bracket; 'label missing' where the run lacks it."""
    b = run["metrics"]["bodies"]["cylinder"]
    cells = []
    for k in _LABELS:
        value = _finite(b.get(k))
        cells.append(f"{_LABELS[k]} missing" if not math.isfinite(value) else
                     f"{_LABELS[k]} {value:.4f} {cell(k, value, value - by_per_d[20][k])}")
    return cells


def repeat_line(lines: list[str], load, rev, by_per_d: dict[int, dict[str, float]]) -> None:
    """The 10 D D/20 run repeated at other code than its record's (RE200_D20_10D_REPEAT), once
    it has completed and D/30 is recorded: its change from the record against the tolerance
    its test sets, a quarter of the recorded D/20-D/30 change (St: a quarter of its band)."""
    repeat, record = load(RE200_D20_10D_REPEAT), load(RE200_RESOLUTION_10D[20])
    if (repeat is None or record is None or repeat.get("status") != "completed"
            or not {20, 30} <= set(by_per_d)):
        return
    same_code = (repeat["provenance"].get("git_revision")
                 == record["provenance"].get("git_revision"))
    def cell(k: str, value: float, change: float) -> str:
        tolerance = repeat_tolerance(k, by_per_d[20][k], by_per_d[30][k])
        verdict = "within" if abs(change) < tolerance else "beyond"
        return f"({change:+.4f}, {verdict} {tolerance:.4f})"

    cells = _d20_change_cells(repeat, by_per_d, cell)
    code = ("at the record's own commit, so one realisation, not a repeat" if same_code
            else f"at {rev(repeat)}, the D/20 row's at {rev(record)}")
    lines += ["", f"The D/20 run repeated ({RE200_D20_10D_REPEAT}, {code}; {wall_time(repeat)}): "
              f"{'; '.join(cells)}. In brackets: the change from the D/20 row and the test's "
              "tolerance, a quarter of the D/20–D/30 change (St: a quarter of its band, as the "
              "D/20–D/30 St change is within the windows' sampling). A repeat beyond it would "
              "put part of the refinement steps on the code or the shedding's realisation, not "
              "on the resolution."]


def shifting_line(lines: list[str], load, rev, by_per_d: dict[int, dict[str, float]]) -> None:
    """The 10 D D/20 run with the shifting coefficient doubled (RE200_D20_10D_SHIFTING_4), once
    it has completed and D/30 is recorded: each coefficient's change from the D/20 row as a
    share of the D/20-D/30 step (its test: the Cl amplitude's share under a half)."""
    shifted = load(RE200_D20_10D_SHIFTING_4)
    if shifted is None or shifted.get("status") != "completed" or not {20, 30} <= set(by_per_d):
        return
    def cell(k: str, value: float, change: float) -> str:
        step = by_per_d[30][k] - by_per_d[20][k]
        share = change / step if step else math.nan
        return f"({change:+.4f}, {100 * share:.0f} % of the D/20–D/30 step {step:+.4f})"

    cells = _d20_change_cells(shifted, by_per_d, cell)
    lines += ["", f"The D/20 run with the shifting coefficient doubled, A = 4 "
              f"({RE200_D20_10D_SHIFTING_4}, {rev(shifted)}; {wall_time(shifted)}): "
              f"{'; '.join(cells)}. On the Taylor–Green vortex matched to the case, A = 4 cuts "
              "the scheme's excess viscosity at D/20 below D/30's, so if that damping carried "
              "the step, the coefficients would move most of the way to D/30's; the test asks "
              "the Cl amplitude to rise by under half of its step (the boundary and shear "
              "layers, about 1.4 dp thick at D/20, then carry the rest)."]


def crossing_cell(summary: dict, run_dir: Path) -> str:
    """'St ± s.e. (n)' from the lift's mean crossings: the summary's values, or, for a run
    recorded before they were, the same :func:`crossing_strouhal` on its forces CSV."""
    metrics = summary["metrics"]
    name = next(iter(metrics["bodies"]))
    b = metrics["bodies"][name]
    if "strouhal_zero_crossing" not in b:
        path = run_dir / f"forces_{name}.csv"
        if not path.exists():
            return "–"
        data = np.genfromtxt(path, delimiter=",", names=True)
        b = crossing_strouhal(data["t"], data["Cl"], summary["config"]["bodies"][name]["diameter"],
                              metrics["inflow_speed_m_s"], b["analysis_window_s"])
    if b["shedding_cycles"] == 0:
        return "steady"
    return (f"{_num(b['strouhal_zero_crossing'], '.4f')} ± "
            f"{_num(b['strouhal_standard_error'], '.4f')} ({b['shedding_cycles']})")


def _cylinder_row(lines: list[str], run: str, s: dict, band: dict, rev, runs: Path) -> None:
    b = s["metrics"]["bodies"]["cylinder"]
    st = _band_mark(b["strouhal"], band["strouhal"]) if "strouhal" in band else "steady"
    amp = (_band_mark(b["cl_amplitude"], band["cl_amplitude"]) if "cl_amplitude" in band
           else _num(b["cl_amplitude"]))
    lines.append(
        f"| {run} | {dp_per_d(s):.0f} | {_blockage_cell(s)} | {scheme_label(s)} | "
        f"{s['config']['time']['integrator']} | "
        f"{_band_mark(b['cd_mean'], band['cd_mean'])} | {amp} | {_num(b['cl_rms'])} | "
        f"{st} | {crossing_cell(s, runs / run) if 'strouhal' in band else 'steady'} | "
        f"{b['analysis_window_s']} | "
        f"{wall_time(s)} | {rev(s)} |")


def speed_accuracy_section(lines: list[str], load, missing, rev, pct, runs: Path) -> None:
    lines += ["### Speed against accuracy, Re = 100", "",
              "Errors against the centre of the published band (Cd 1.355, St 0.1675). This is "
              "the trade a user makes: particles, steps and wall time on the 2-core machine.",
              "A spectral-peak quality below about 20 means no clear shedding (the St of that "
              "row is noise).", "",
              "| scheme | D/dp | integrator | particles | steps | wall time | mean Cd | "
              "Cd error | Cl amplitude | St | St error | peak quality | commit |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    found = False
    rows = []
    # The production run (cylinder-re100: D/15, Verlet) is the study's D/15 Verlet point.
    for name in ["cylinder-re100", *(p.name for p in runs.glob("cylinder-re100-d-over-dp-*"))]:
        s = load(name)
        if s is None:
            continue
        found = True
        if s.get("status") == "completed":
            rows.append(((scheme_label(s), dp_per_d(s), s["config"]["time"]["integrator"]), s))
    for (scheme, per_d, integrator), s in sorted(rows, key=lambda row: row[0]):
        b = s["metrics"]["bodies"]["cylinder"]
        cd_err = (b["cd_mean"] - RE100_REFERENCE["cd_mean"]) / RE100_REFERENCE["cd_mean"]
        st_err = (b["strouhal"] - RE100_REFERENCE["strouhal"]) / RE100_REFERENCE["strouhal"]
        lines.append(
            f"| {scheme} | {per_d:.0f} | {integrator} | "
            f"{s['particles']['total']} | {s['steps']} | {s['wall_time_s']:.0f} s | "
            f"{b['cd_mean']:.3f} | {pct(cd_err)} | "
            f"{_band_mark(b['cl_amplitude'], BANDS['cylinder-re100']['cl_amplitude'])} | "
            f"{_num(b['strouhal'])} | {pct(st_err)} | "
            f"{b['spectrum_peak_quality']:.0f} | {rev(s)} |")
    if not found:
        lines.append(missing("cylinder-re100-d-over-dp-*"))
    lines.append("")


def currents_section(lines: list[str], load, missing, rev, pct, runs: Path,
                     images: Path) -> None:
    lines += ["## The paper's Table 3 currents (D = 0.1 m, ν = 1e-6 m²/s)", "",
              "Re = 214 is compared with the nearest published band (Re 200: Cd 1.17–1.40, Cl "
              "amplitude 0.50–0.75, St 0.19–0.20). For Re ≥ 1e4 no published target fits a "
              "resolved SPH run: with "
              "D/dp = 15 (2D; 6 in 3D) the boundary layer (thickness about D/sqrt(Re), 0.01 D "
              "at Re 1e4) is below one particle, so separation is set by the resolution and "
              "the SPS model, "
              "not by the physics; the nearest band is the subcritical Cd of about 1.0–1.2 "
              "(a 3D turbulent wake, which a 2D run cannot have).", "",
              "| run | Re | U (m/s) | D/dp | mean Cd | Cl amplitude | "
              "lift amplitude (N/m in 2D, N in 3D) | St | wall time | commit |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for run in CURRENT_RUNS:
        s = load(run)
        if s is None:
            lines.append(missing(run))
            continue
        label = f"{run} (rigid lid)" if s["config"]["boundaries"].get("lid") else run
        if s.get("status") != "completed":
            d = s.get("diagnostic", {})
            cause = str(d.get("likely_cause", s.get("reason", ""))).replace("|", "/")
            lines.append(f"| {label} | failed at step {d.get('step', '?')}, t = "
                         f"{_num(d.get('time_s'), '.4g')} s of {s['config']['time']['end']:g} s: "
                         f"{cause} | | | | | | | {s['wall_time_s']:.0f} s | {rev(s)} |")
            continue
        m = s["metrics"]
        name = next(iter(m["bodies"]))
        b = m["bodies"][name]
        if m["reynolds"] < 1000 and run in CURRENTS:  # the 2D Re 200 band fits 2D runs only
            band = BANDS["cylinder-re200"]
            cd, amp, st = (_nearest_band_mark(b.get(key), band[key])
                           for key in ("cd_mean", "cl_amplitude", "strouhal"))
        elif m["reynolds"] < 1000:
            cd, amp, st = (_num(b.get(key)) for key in ("cd_mean", "cl_amplitude", "strouhal"))
        else:
            cd = _nearest_band_mark(b.get("cd_mean"), SUBCRITICAL_CD)
            amp, st = _num(b.get("cl_amplitude")), _num(b.get("strouhal"))
        lines.append(
            f"| {label} | {m['reynolds']:.4g} | {m['inflow_speed_m_s']:.4g} | {dp_per_d(s):.0f} | "
            f"{cd} | {amp} | {_num(b.get('fy_amplitude_n'), '.4g')} | {st} | "
            f"{s['wall_time_s']:.0f} s | {rev(s)} |")
    lines.append("")
    alt = {"current_lift_histories.png": "lift coefficient histories",
           "current_lift_against_re.png": "lift force against Re"}
    for image in plot_currents(runs, images):
        lines += [f"![{alt[image]}](img/{image})", ""]


def plot_currents(runs: Path, images: Path) -> list[str]:
    """The Figs. 11-12 lift histories (2D and 3D runs) and the Fig. 13 lift against Re (2D per
    metre of cylinder, 3D per metre of wetted length); the names of the images written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series, points, points_3d = [], [], []
    for run in CURRENT_RUNS:
        summary = runs / run / "summary.json"
        if not summary.exists():
            continue
        recorded = json.loads(summary.read_text())
        if recorded.get("status") != "completed":
            continue
        metrics = recorded["metrics"]
        body = next(iter(metrics["bodies"]))
        path = runs / run / f"forces_{body}.csv"
        if path.exists():
            # In D/U, so that currents 470 times apart in speed share one time axis.
            time_unit = (recorded["config"]["bodies"][body]["diameter"]
                         / metrics["inflow_speed_m_s"])
            series.append((run, time_unit, np.genfromtxt(path, delimiter=",", names=True)))
        b = metrics["bodies"][body]
        # Per metre: the reference area is D times the wetted length (times 1 m in 2D).
        lift = (b.get("fy_amplitude_n") or math.nan) * (
            recorded["config"]["bodies"][body]["diameter"] / (b.get("reference_area") or math.nan))
        if math.isfinite(lift):
            (points if run in CURRENTS else points_3d).append((metrics["reynolds"], lift))
    if not series:
        return []
    images.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(len(series), 1, figsize=(7, 2.2 * len(series)), squeeze=False)
    for ax, (run, time_unit, data) in zip(axes[:, 0], series, strict=True):
        ax.plot(data["t"] / time_unit, data["Cl"], lw=0.8)
        ax.set_ylabel("Cl")
        ax.set_title(f"{run} (D/U = {time_unit:.4g} s)", fontsize=9)
    axes[-1, 0].set_xlabel("t U / D")
    fig.tight_layout()
    fig.savefig(images / "current_lift_histories.png", dpi=110)
    plt.close(fig)
    if not points and not points_3d:
        return ["current_lift_histories.png"]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for values, style, label in ((points, "o-", "2D"),
                                 (points_3d, "s", "3D, per metre of wetted length")):
        if values:
            re, lift = np.array(sorted(values)).T
            ax.loglog(re, lift, style, label=label)
    ax.legend(fontsize=8)
    ax.set_xlabel("Re")
    ax.set_ylabel("lift amplitude (N per metre of cylinder)")
    ax.set_title("Lift force against Re (the paper's Fig. 13)")
    fig.tight_layout()
    fig.savefig(images / "current_lift_against_re.png", dpi=110)
    plt.close(fig)
    return ["current_lift_histories.png", "current_lift_against_re.png"]


def extremes_section(lines: list[str], load, missing, rev) -> None:
    lines += ["## Stability at the extremes", "",
              "A small cylinder-re100 (12 D × 8 D at D/8, 0.4 s) pushed to each extreme; each "
              "either stays bounded or stops with the guard's diagnostic.", "",
              "| extreme | outcome | at step / time | likely cause (guard) or Cd, Cl rms | "
              "commit |", "|---|---|---|---|---|"]
    for name in EXTREMES:
        s = load(f"stability-{name}")
        if s is None:
            lines.append(missing(f"stability-{name}"))
            continue
        if s["status"] == "completed":
            b = s["metrics"]["bodies"]["cylinder"]
            lines.append(f"| {name} | bounded to the end | {s['steps']} steps | Cd "
                         f"{b['cd_mean']:.3f}, Cl rms {b['cl_rms']:.3f} | {rev(s)} |")
        else:
            d = s["diagnostic"]
            cause = d["likely_cause"].replace("|", "/")
            lines.append(f"| {name} | stopped by the guard | step {d['step']}, t = "
                         f"{d['time_s']:.4g} s | {cause} | {rev(s)} |")
    lines.append("")


def flow_sections(lines: list[str], load, missing, rev, pct, runs: Path, images: Path) -> None:
    poiseuille_section(lines, load, missing, rev, pct)
    dfg_section(lines, load, missing, rev, pct, runs)
    dfg_reference_section(lines, load, rev, pct, runs, images)
    dfg_background_section(lines, load, rev, pct, runs)
    cylinder_section(lines, load, missing, rev, pct, runs)
    background_section(lines, load, runs)
    re100_background_section(lines, load, rev, pct)
    speed_accuracy_section(lines, load, missing, rev, pct, runs)
    currents_section(lines, load, missing, rev, pct, runs, images)
    extremes_section(lines, load, missing, rev)
