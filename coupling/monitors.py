"""Case-specific measurements: what each ``case.type`` samples, its metrics and its plots.

A monitor samples the Simulation at the series interval, writes its CSV, and at the end turns
what it saw into ``summary.json`` metrics (each with its unit in the key name) and PNG plots.
"""

from __future__ import annotations

import csv
import logging
import math
from pathlib import Path

import numpy as np

from coupling.config import CaseConfig
from coupling.output import CsvSeries
from fluid.particles import FLUID
from fluid.simulation import Simulation

REFERENCE_DIR = Path(__file__).parent / "references"
MARTIN_MOYCE_SERIES = "mm_a2.25in"


def read_reference_series(name: str, path: Path | None = None) -> np.ndarray:
    """(T, Z) rows of one series of ``dam_break_front.csv`` (Martin & Moyce 1952 etc.)."""
    path = path or REFERENCE_DIR / "dam_break_front.csv"
    rows = []
    with path.open() as handle:
        lines = [line for line in handle if not line.startswith("#")]
    for row in csv.DictReader(lines):
        if row["series"] == name:
            rows.append((float(row["T"]), float(row["Z"])))
    if not rows:
        raise KeyError(f"no series '{name}' in {path}")
    return np.array(rows)


def surge_front_position(sim: Simulation) -> float:
    """x of the surge front: the largest fluid x plus dp/2 (a particle fills ±dp/2)."""
    p = sim.particles
    return float(np.max(p.position[p.kind == FLUID, 0])) + 0.5 * sim.scheme.dp


def front_error_against_reference(
    front: np.ndarray, reference: np.ndarray, t_max: float
) -> dict:
    """Relative error of Z(T) against reference points with T ≤ t_max, by linear interpolation
    of the simulated front at the reference times."""
    ref = reference[reference[:, 0] <= t_max]
    if front.shape[0] < 2 or front[-1, 0] < ref[-1, 0]:
        return {"front_error_max_rel": math.nan, "front_error_mean_rel": math.nan,
                "front_points_compared": 0}
    z_sim = np.interp(ref[:, 0], front[:, 0], front[:, 1])
    rel = (z_sim - ref[:, 1]) / ref[:, 1]
    return {
        "front_error_max_rel": float(np.max(np.abs(rel))),
        "front_error_mean_rel": float(np.mean(np.abs(rel))),
        "front_error_signed_rel": [float(x) for x in rel],
        "front_reference_T": [float(x) for x in ref[:, 0]],
        "front_points_compared": int(ref.shape[0]),
    }


class Monitor:
    """Energies and probe pressures; the base of every case type."""

    def __init__(self, cfg: CaseConfig, out_dir: Path, resume_time: float | None) -> None:
        self.cfg = cfg
        self.out_dir = out_dir
        self.probes = np.array(cfg.output.probes, dtype=float).reshape(-1, cfg.dim)
        self.energies = CsvSeries(out_dir / "energies.csv", ["t", "kinetic_J", "potential_J",
                                                             "total_J"], resume_time=resume_time)
        self.probe_series = None
        if len(self.probes):
            names = [f"p{i}_Pa" for i in range(len(self.probes))]
            self.probe_series = CsvSeries(out_dir / "probes.csv", ["t", *names],
                                          resume_time=resume_time)

    last_sample_time = -math.inf
    #: the most fluid particles found inside the walls at an output time (since the start or
    #: the last resume)
    fluid_in_walls_max = 0

    def start(self, sim: Simulation) -> None:
        """Called once at t = 0 (not on resume), before the first sample."""

    def on_step(self, sim: Simulation) -> None:
        """Called after every step (the flow monitors integrate forces here)."""

    def snapshot(self, sim: Simulation) -> None:
        """Called at every output interval (the flow monitors write body-surface data)."""
        self.check_wall_leaks(sim)

    def check_wall_leaks(self, sim: Simulation) -> None:
        """Warn in run.log when more fluid than before has got into the walls."""
        count, deepest = sim.fluid_inside_walls()
        if count > self.fluid_in_walls_max:
            where = [round(float(x), 4) for x in sim.particles.position[deepest]]
            logging.getLogger("sphfsi").warning(
                "t = %.6g s: %d fluid particle(s) inside the walls (more than dp/2 beyond a "
                "wall's inner face; the deepest at %s): the walls are too soft for this flow "
                "there; raise fluid.c0_factor or refine fluid.dp", sim.time, count, where)
            self.fluid_in_walls_max = count

    def sample(self, sim: Simulation) -> None:
        """Append one row to each series; a second call at the same time does nothing."""
        if sim.time <= self.last_sample_time:
            return
        self.last_sample_time = sim.time
        self._sample(sim)

    def _sample(self, sim: Simulation) -> None:
        kinetic, potential = sim.energies()
        self.energies.append([sim.time, kinetic, potential, kinetic + potential])
        if self.probe_series is not None:
            self.probe_series.append([sim.time, *sim.probe_pressure(self.probes)])

    def close(self) -> None:
        self.energies.close()
        if self.probe_series is not None:
            self.probe_series.close()

    def metrics(self, sim: Simulation) -> dict:
        p = sim.particles
        mass = float(np.sum(p.mass[p.kind == FLUID]))
        return {
            "fluid_mass_kg": mass,
            "mass_change_rel": (mass - sim.initial_fluid_mass) / sim.initial_fluid_mass,
            "max_speed_m_s": sim.max_speed(),
            "fluid_in_walls_max": self.fluid_in_walls_max,
        }

    def plot(self, plt) -> list[Path]:
        data = _read_csv(self.out_dir / "energies.csv")
        if data is None:
            return []
        fig, ax = plt.subplots(figsize=(6, 4))
        t = data["t"]
        ax.plot(t, data["kinetic_J"] - data["kinetic_J"][0], label="kinetic − initial")
        ax.plot(t, data["potential_J"] - data["potential_J"][0], label="potential − initial")
        ax.plot(t, data["total_J"] - data["total_J"][0], label="total − initial")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("energy change (J" + ("/m" if self.cfg.dim == 2 else "") + ")")
        ax.legend()
        ax.set_title(f"{self.cfg.case.name}: energies")
        paths = [_save(fig, self.out_dir / "energies.png", plt)]
        if self.probe_series is not None:
            probes = _read_csv(self.out_dir / "probes.csv")
            fig, ax = plt.subplots(figsize=(6, 4))
            for name in probes.dtype.names[1:]:
                ax.plot(probes["t"], probes[name], label=name)
            ax.set_xlabel("t (s)")
            ax.set_ylabel("pressure (Pa)")
            ax.legend()
            paths.append(_save(fig, self.out_dir / "probes.png", plt))
        return paths


class HydrostaticMonitor(Monitor):
    """A tank at rest: bottom pressure against ρ0 g (H − z), residual speeds, mass."""

    def __init__(self, cfg: CaseConfig, out_dir: Path, resume_time: float | None) -> None:
        super().__init__(cfg, out_dir, resume_time)
        if not len(self.probes):
            raise ValueError("a hydrostatic case needs output.probes (the first one near the "
                             "bottom)")
        self.speed = CsvSeries(out_dir / "max_speed.csv", ["t", "max_speed_m_s"],
                               resume_time=resume_time)

    def _sample(self, sim: Simulation) -> None:
        super()._sample(sim)
        self.speed.append([sim.time, sim.max_speed()])

    def close(self) -> None:
        super().close()
        self.speed.close()

    def metrics(self, sim: Simulation) -> dict:
        out = super().metrics(sim)
        cfg = self.cfg
        g = cfg.fluid.gravity
        surface = cfg.geometry.water_origin[-1] + cfg.geometry.water_size[-1]
        z_probe = self.probes[0, -1]
        analytic = cfg.fluid.rho0 * g * (surface - z_probe)
        probes = _read_csv(self.out_dir / "probes.csv")
        window = probes["t"] >= sim.time - cfg.metrics.average_window - 1e-12
        measured = float(np.mean(probes["p0_Pa"][window]))
        speeds = _read_csv(self.out_dir / "max_speed.csv")
        settled = speeds["t"] >= cfg.metrics.settle_time
        max_speed = float(np.max(speeds["max_speed_m_s"][settled])) if settled.any() else math.nan
        scale = math.sqrt(g * cfg.water_height)
        out.update({
            "bottom_pressure_Pa": measured,
            "bottom_pressure_analytic_Pa": analytic,
            "bottom_pressure_error_rel": (measured - analytic) / analytic,
            "probe_height_m": float(z_probe),
            "max_speed_after_settling_m_s": max_speed,
            "max_speed_after_settling_over_sqrt_gH": max_speed / scale,
        })
        return out


class DamBreakMonitor(Monitor):
    """Martin & Moyce dam break: the surge front Z = x/a against T = t·sqrt(2g/a)."""

    def __init__(self, cfg: CaseConfig, out_dir: Path, resume_time: float | None) -> None:
        super().__init__(cfg, out_dir, resume_time)
        self.column_width = cfg.geometry.water_size[0]
        self.left = cfg.geometry.water_origin[0]
        self.front = CsvSeries(out_dir / "surge_front.csv", ["T", "Z"], resume_time=(
            None if resume_time is None else self.dimensionless_time(resume_time)
        ), time_column="T")

    def dimensionless_time(self, t: float) -> float:
        return t * math.sqrt(2.0 * self.cfg.fluid.gravity / self.column_width)

    def _sample(self, sim: Simulation) -> None:
        super()._sample(sim)
        z = (surge_front_position(sim) - self.left) / self.column_width
        self.front.append([self.dimensionless_time(sim.time), z])

    def close(self) -> None:
        super().close()
        self.front.close()

    def metrics(self, sim: Simulation) -> dict:
        out = super().metrics(sim)
        front = _read_csv(self.out_dir / "surge_front.csv")
        table = np.column_stack([front["T"], front["Z"]])
        reference = read_reference_series(MARTIN_MOYCE_SERIES)
        out.update(front_error_against_reference(table, reference, self.cfg.metrics.front_t_max))
        out["front_reference"] = "Martin & Moyce 1952, a = 2.25 in (n² = 2)"
        out["front_T_max"] = self.cfg.metrics.front_t_max
        out["column_width_m"] = self.column_width
        return out

    def plot(self, plt) -> list[Path]:
        paths = super().plot(plt)
        front = _read_csv(self.out_dir / "surge_front.csv")
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(front["T"], front["Z"], "-", label=f"sphfsi ({self.cfg.time.integrator})")
        for name, marker, label in ((MARTIN_MOYCE_SERIES, "o", "a = 2.25 in"),
                                    ("mm_a1.125in", "s", "a = 1.125 in")):
            ref = read_reference_series(name)
            ax.plot(ref[:, 0], ref[:, 1], marker, mfc="none", label=f"Martin & Moyce, {label}")
        ax.axvline(self.cfg.metrics.front_t_max, color="0.7", lw=0.8)
        ax.set_xlabel("T = t·sqrt(2g/a)")
        ax.set_ylabel("Z = x_front / a")
        t_last = max(float(front["T"][-1]), 1.0)
        ax.set_xlim(0, t_last)
        ax.set_ylim(0, 1.2 * float(np.max(front["Z"])))
        ax.legend()
        ax.set_title(f"{self.cfg.case.name}: surge front")
        paths.append(_save(fig, self.out_dir / "surge_front.png", plt))
        return paths


MONITORS = {"tank": Monitor, "hydrostatic": HydrostaticMonitor, "dam_break": DamBreakMonitor}


def make_monitor(cfg: CaseConfig, out_dir: Path, resume_time: float | None,
                 sim: Simulation | None = None, surfaces: list | None = None) -> Monitor:
    if cfg.case.type in ("flow", "poiseuille"):
        from coupling.flow_monitors import FlowMonitor, PoiseuilleMonitor

        cls = FlowMonitor if cfg.case.type == "flow" else PoiseuilleMonitor
        return cls(cfg, out_dir, resume_time, sim, surfaces or [])
    return MONITORS[cfg.case.type](cfg, out_dir, resume_time)


def _read_csv(path: Path) -> np.ndarray | None:
    if not path.exists():
        return None
    data = np.genfromtxt(path, delimiter=",", names=True)
    return np.atleast_1d(data)


def _save(fig, path: Path, plt) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
