"""What the flow cases measure: body forces and coefficients, the mass flux through open
boundaries, the body-surface data the coupling uses, and the Poiseuille start-up profile.

Forces are evaluated after every step and averaged over each series interval, so that the
rows of ``forces_<body>.csv`` are interval means (the weakly compressible pressure carries
acoustic noise at the step scale, which plain sampling would alias into the spectrum).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
from scipy.spatial import cKDTree

from coupling.config import CaseConfig
from coupling.force_analysis import (
    analysis_window,
    blockage_corrected,
    body_metrics,
    poiseuille_startup_velocity,
    relative_l2_error,
)
from coupling.monitors import Monitor, _read_csv, _save
from coupling.output import CsvSeries
from coupling.recorder import INTERFACE_NAME, HistoryWriter, InterfaceRecorder, sum_by_group
from fluid.forces import BodyForces
from fluid.particles import FLUID
from fluid.simulation import Simulation

SURFACE_FORMAT_VERSION = 2  # 2: the inner body particles' forces lumped onto the surface


def body_reference(cfg: CaseConfig, body) -> tuple[float, float]:
    """(reference speed, reference area) of a body's force coefficients."""
    speed = body.reference_speed or cfg.inflow_speed
    if body.reference_area > 0.0:
        return speed, body.reference_area
    if cfg.dim == 2:
        return speed, body.diameter
    return speed, body.diameter * cfg.water_level


def cross_flow_blockage(cfg: CaseConfig) -> float:
    """β = D/H of a case that :func:`coupling.force_analysis.blockage_corrected` models: one
    fixed, uncoupled circular cylinder (no bar) in a 2D domain periodic across the flow (period
    H), an open inflow of uniform profile upstream, and coefficients on U and D. Anything else
    raises ValueError, saying what differs."""
    reasons = []
    if cfg.dim != 2 or len(cfg.bodies) != 1:
        reasons.append(f"{cfg.dim}D, with {len(cfg.bodies)} body or bodies")
    else:
        name, body = cfg.bodies[0]
        if body.shape != "cylinder":
            reasons.append(f"body {name!r} is a {body.shape!r}")
        if body.motion != "none" or cfg.coupled:
            reasons.append(f"body {name!r} moves")
        if body.reference_area > 0.0 or body.reference_speed > 0.0:
            reasons.append(f"body {name!r} has its own reference speed or area")
    if cfg.boundaries.y != "periodic":
        # No-slip side walls add their own boundary layers, which the correction leaves out.
        reasons.append(f"boundaries.y = {cfg.boundaries.y!r}, not 'periodic'")
    if cfg.boundaries.x != "open" or cfg.flow.profile != "uniform":
        reasons.append(f"boundaries.x = {cfg.boundaries.x!r} with a {cfg.flow.profile!r} "
                       f"inflow, not an open, uniform one")
    if reasons:
        raise ValueError("the blockage correction is for one fixed cylinder in a uniform stream, "
                         "periodic across it, in 2D; here: " + "; ".join(reasons))
    return cfg.bodies[0][1].diameter / cfg.geometry.tank_size[1]


def moment_point(cfg: CaseConfig, body) -> np.ndarray:
    if body.moment_point:
        return np.array(body.moment_point, dtype=float)
    if cfg.dim == 2:
        return np.array(body.center, dtype=float)
    return np.array([body.center[0], body.center[1], 0.0])


class StripForces:
    """One body's force in strips along an axis (``bodies.<name>.strip_edges``): each strip's
    pressure + viscous force as the interval mean over the steps since the last sample, the
    same mean as the body's row of ``forces_<body>.csv``, written to
    ``forces_<body>_strips.csv``. A particle's strip is fixed by its position when the run (or
    its resume) starts, so that a strip's particles stay the same on a body the coupling
    moves."""

    def __init__(self, sim: Simulation, body_id: int, axis: int, edges: list[float],
                 path: Path, resume_time: float | None) -> None:
        self.count = len(edges) - 1
        self.dim = sim.dim
        where = sim.particles.position[sim.body_members(body_id), axis]
        strip = np.searchsorted(np.asarray(edges, dtype=float), where, side="right") - 1
        # Particles outside the edges go to an overflow strip that is never written.
        self.strip = np.where((strip >= 0) & (strip < self.count), strip, self.count)
        columns = ["t"] + [f"s{k}_F{a}" for k in range(self.count) for a in "xyz"[: self.dim]]
        self.series = CsvSeries(path, columns, resume_time=resume_time)
        self._sum = np.zeros((self.count, self.dim))
        self._weight = 0.0

    def totals(self, force: np.ndarray) -> np.ndarray:
        """(strips, dim): the sum of the per-member ``force`` in each strip."""
        return sum_by_group(self.strip, force, self.count + 1)[: self.count]

    def accumulate(self, dt: float, force: np.ndarray) -> None:
        self._sum += dt * self.totals(force)
        self._weight += dt

    def sample(self, t: float, instant: Callable[[], np.ndarray]) -> None:
        """Write the mean since the last sample (when no step was summed, that of
        ``instant()``, the per-member force now), and start a new interval."""
        mean = self._sum / self._weight if self._weight > 0.0 else self.totals(instant())
        self.series.append([t, *mean.ravel()])
        self._sum[:] = 0.0
        self._weight = 0.0


class FlowMonitor(Monitor):
    """Flow past bodies: forces, coefficients, Strouhal number, mass flux, surface data."""

    def __init__(self, cfg: CaseConfig, out_dir: Path, resume_time: float | None,
                 sim: Simulation, surfaces: list[dict]) -> None:
        super().__init__(cfg, out_dir, resume_time)
        self.sim = sim
        self.surfaces = surfaces
        self.forces = BodyForces(sim, [moment_point(cfg, b) for _, b in cfg.bodies])
        # The most fluid particles found inside each body at an output time (since the start
        # or the last resume): a leak shows here, and in run.log, long before it destabilises
        # the run (the 3D pier at D/5 leaked for ~0.5 s before its density guard fired).
        self.fluid_inside_max = [0] * len(cfg.bodies)
        self._surface_lump = self._lumpings(sim, surfaces, check_layout=resume_time is None)
        axes = "xyz"[: cfg.dim]
        moments = ["Mz"] if cfg.dim == 2 else ["Mx", "My", "Mz"]
        # The background pressure's part of each body's force, summed with the rest every
        # step (it costs one more pass over the body's particles, none without P_b). A run
        # resumed from files written before these columns existed keeps their old layout.
        self.with_background = sim.scheme.background_pressure != 0.0 and not (
            resume_time is not None and cfg.bodies
            and _csv_header_lacks(out_dir / f"forces_{cfg.bodies[0][0]}.csv", "Fx_background"))
        self.force_columns = (["t"] + [f"F{a}" for a in axes] + moments
                              + [f"F{a}_pressure" for a in axes]
                              + ([f"F{a}_background" for a in axes] if self.with_background
                                 else [])
                              + ["Cd", "Cl"])
        self.series = {
            name: CsvSeries(out_dir / f"forces_{name}.csv", self.force_columns,
                            resume_time=resume_time)
            for name, _ in cfg.bodies
        }
        self.flux = None
        if sim.open_boundaries is not None:
            self.flux = CsvSeries(out_dir / "mass_flux.csv",
                                  ["t", "inflow_kg_s", "outflow_kg_s", "fluid_mass_kg"],
                                  resume_time=resume_time)
            ob = sim.open_boundaries
            self._flux_last = (sim.time, ob.mass_in, ob.mass_out)
        self.strips = {
            i: StripForces(sim, i, "xyz".index(body.strip_axis), list(body.strip_edges),
                           out_dir / f"forces_{name}_strips.csv", resume_time)
            for i, (name, body) in enumerate(cfg.bodies) if body.strip_edges
        }
        self.history = None
        if cfg.coupled and cfg.coupling.mode == "one-way" and cfg.structure.model == "elastic":
            body_id, name, _ = cfg.coupled_body
            recorder = InterfaceRecorder(sim, body_id, surfaces[body_id], cfg.structure_origin,
                                         cfg.interface_axis)
            self.history = HistoryWriter(recorder, out_dir / INTERFACE_NAME, name,
                                         cfg.coupling_interval, resume_time)
        self._reset_accumulators()

    def _reset_accumulators(self) -> None:
        n_force = (self.cfg.dim * (3 if self.with_background else 2)
                   + (1 if self.cfg.dim == 2 else 3))
        self._sum = np.zeros((len(self.cfg.bodies), n_force))
        self._weight = 0.0

    def _loads(self, on_body=None) -> np.ndarray:
        """Per body: force, moment, pressure force and (``with_background``) the background
        pressure's force; ``on_body(id, members, force)`` sees the per-particle forces on the
        way."""
        rows = []
        for i in range(len(self.cfg.bodies)):
            members, pressure, viscous = self.forces.particle_forces(i)
            load = self.forces.load_from(i, members, pressure, viscous)
            if on_body is not None:
                on_body(i, members, pressure + viscous)
            parts = [load.force, load.moment, load.pressure_force]
            if self.with_background:
                parts.append(self.forces.background_force(i, pressure))
            rows.append(np.concatenate(parts))
        return np.array(rows).reshape(len(self.cfg.bodies), -1)

    def _record(self, sim: Simulation, first: bool = False):
        if self.history is None:
            return None
        body_id = self.history.recorder.body_id

        def on_body(i, _members, force):
            if i == body_id:
                (self.history.first if first else self.history.on_step)(sim, force)
        return on_body

    def _per_particle(self, sim: Simulation):
        """The per-particle hook of a step: the interface history's and the strips'."""
        record = self._record(sim)
        if not self.strips:
            return record

        def on_body(i, members, force):
            if record is not None:
                record(i, members, force)
            if i in self.strips:
                self.strips[i].accumulate(sim.last_dt, force)
        return on_body

    def on_step(self, sim: Simulation) -> None:
        if self.cfg.bodies:
            self._sum += sim.last_dt * self._loads(self._per_particle(sim))
            self._weight += sim.last_dt

    def start(self, sim: Simulation) -> None:
        """At t = 0 (not on resume): the first interface frame."""
        if self.history is not None:
            self._loads(self._record(sim, first=True))

    def _sample(self, sim: Simulation) -> None:
        super()._sample(sim)
        if self.cfg.bodies:
            loads = self._sum / self._weight if self._weight > 0.0 else self._loads()
            self._reset_accumulators()
            for i, (name, body) in enumerate(self.cfg.bodies):
                speed, area = body_reference(self.cfg, body)
                q = 0.5 * self.cfg.fluid.rho0 * speed * speed * area
                fx, fy = loads[i, 0], loads[i, 1]
                self.series[name].append([sim.time, *loads[i], fx / q, fy / q])
            for i, strips in self.strips.items():
                strips.sample(sim.time, lambda i=i: np.add(*self.forces.particle_forces(i)[1:]))
        if self.flux is not None:
            ob = sim.open_boundaries
            t0, m_in0, m_out0 = self._flux_last
            span = sim.time - t0
            if span > 0.0:
                fluid_mass = float(np.sum(sim.particles.mass[sim.particles.kind == FLUID]))
                self.flux.append([sim.time, (ob.mass_in - m_in0) / span,
                                  (ob.mass_out - m_out0) / span, fluid_mass])
            self._flux_last = (sim.time, ob.mass_in, ob.mass_out)

    def _lumpings(self, sim: Simulation, surfaces: list[dict],
                  check_layout: bool) -> list[np.ndarray]:
        """Per body, for each of its particles (identity order), the row of its surface whose
        particle is nearest to it in the body as built: decided on the built layout, not the
        current one, so that a resumed run whose body has moved or bent lumps exactly as the
        original did. ``check_layout`` (a fresh start, where the bodies are as built) checks
        that the built layout is the simulation's, body by body."""
        from coupling.runner import body_particle_sets

        lumps = []
        for body_id, built_set in enumerate(body_particle_sets(self.cfg)):
            built = built_set.position
            members = sim.body_members(body_id)
            current = sim.particles.position[members]
            if built.shape != current.shape or (
                    check_layout and not np.allclose(built, current, rtol=0.0, atol=1e-12)):
                raise ValueError(f"body {self.cfg.bodies[body_id][0]!r}: its particles as built "
                                 "are not the simulation's (in identity order)")
            on_surface = np.searchsorted(sim.particles.ident[members],
                                         surfaces[body_id]["ident"])
            lumps.append(cKDTree(built[on_surface]).query(built)[1])
        return lumps

    def snapshot(self, sim: Simulation) -> None:
        """Append the body-surface data at this time to ``body_surface_<name>.h5``. The
        force of each of the body's inner particles is added to its nearest surface
        particle's, so that the surface forces add up to the body's force."""
        p = sim.particles
        index_of = np.empty(int(p.ident.max()) + 1, dtype=np.int64)
        index_of[p.ident] = np.arange(p.count)
        for i, (name, _) in enumerate(self.cfg.bodies):
            surface = self.surfaces[i]
            _, pressure_force, viscous_force = self.forces.particle_forces(i)
            rows = index_of[surface["ident"]]
            force = sum_by_group(self._surface_lump[i], pressure_force + viscous_force,
                                 surface["ident"].shape[0])
            write_surface_frame(self.out_dir / f"body_surface_{name}.h5", sim.time,
                                sim.step_count, p.position[rows], surface["normal"],
                                surface["area"], sim.gauge_pressure()[rows], force,
                                0.5 * sim.scheme.dp,
                                background_force=self.forces.background_force(
                                    i, pressure_force))
        super().snapshot(sim)
        self._check_leaks(sim)

    def _check_leaks(self, sim: Simulation) -> None:
        for body, count in sim.fluid_inside_bodies().items():
            if count > self.fluid_inside_max[body]:
                logging.getLogger("sphfsi").warning(
                    "t = %.6g s: %d fluid particle(s) inside body %r (more than dp/2 behind its "
                    "surface): its wall is too thin or too coarse for this flow; refine "
                    "fluid.dp", sim.time, count, self.cfg.bodies[body][0])
                self.fluid_inside_max[body] = count

    def close(self) -> None:
        super().close()
        for series in self.series.values():
            series.close()
        for strips in self.strips.values():
            strips.series.close()
        if self.flux is not None:
            self.flux.close()

    def metrics(self, sim: Simulation) -> dict:
        out = super().metrics(sim)
        cfg = self.cfg
        out["reynolds"] = cfg.reynolds
        out["inflow_speed_m_s"] = cfg.inflow_speed
        bodies = {}
        for i, (name, body) in enumerate(cfg.bodies):
            data = _read_csv(self.out_dir / f"forces_{name}.csv")
            speed, area = body_reference(cfg, body)
            window = list(cfg.metrics.analysis_window) or None
            try:
                stats = body_metrics(data["t"], data["Fx"], data["Fy"], cfg.fluid.rho0, speed,
                                     area, body.diameter, window)
            except (ValueError, TypeError) as exc:
                stats = {"error": str(exc)}
            stats["reference_speed_m_s"] = speed
            stats["reference_area"] = area
            dynamic_force = 0.5 * cfg.fluid.rho0 * speed**2 * area
            background, source = None, None
            if data is not None and "Fx_background" in (data.dtype.names or ()):
                background = background_drag_series(
                    data["t"], data["Fx_background"], stats.get("analysis_window_s", window),
                    dynamic_force)
                source = "forces"
            if background is None:
                background = background_drag(self.out_dir / f"body_surface_{name}.h5", window,
                                             dynamic_force)
                source = "surface_frames"
            if background is not None:
                stats["cd_background"] = background
                stats["cd_background_from"] = source
            stats["fluid_inside_max"] = self.fluid_inside_max[i]
            if body.motion == "oscillation" and data is not None and data.size > 8:
                stats.update(oscillation_coefficients(cfg, body, data, window))
            if "error" not in stats:
                try:
                    blockage = cross_flow_blockage(cfg)
                except ValueError:
                    pass  # not a case the correction models
                else:
                    # St only: for the Re 200 case the St correction agreed at 20 D and 10 D
                    # across (+0.1 %), missed at 25 D (-0.8 % against 0.5 %), and the Cd and
                    # Cl ones failed (tests/test_validation_flow.py).
                    corrected = blockage_corrected(stats["cd_mean"], stats["cl_amplitude"],
                                                   stats["strouhal"], blockage)
                    stats["blockage_corrected"] = {
                        k: corrected[k] for k in ("strouhal", "epsilon", "blockage")}
            bodies[name] = stats
        out["bodies"] = bodies
        if self.flux is not None:
            flux = _read_csv(self.out_dir / "mass_flux.csv")
            if flux is not None and flux.size:
                t = flux["t"]
                second_half = t >= 0.5 * t[-1]
                m_in = float(np.mean(flux["inflow_kg_s"][second_half]))
                m_out = float(np.mean(flux["outflow_kg_s"][second_half]))
                out["mass_flux"] = {
                    "inflow_mean_kg_s": m_in, "outflow_mean_kg_s": m_out,
                    "imbalance_rel": (m_in - m_out) / m_in if m_in else math.nan,
                    "expected_kg_s": self._expected_flux(),
                    "window_s": [float(t[second_half][0]), float(t[-1])],
                }
        return out

    def _expected_flux(self) -> float:
        """ρ U times the inlet's cross-section (per metre in 2D)."""
        cfg = self.cfg
        size = cfg.geometry.tank_size
        section = cfg.water_level if cfg.dim == 2 else size[1] * cfg.water_level
        return cfg.fluid.rho0 * cfg.inflow_speed * section

    def plot(self, plt) -> list[Path]:
        paths = super().plot(plt)
        for name, _ in self.cfg.bodies:
            data = _read_csv(self.out_dir / f"forces_{name}.csv")
            if data is None or data.size < 2:
                continue
            fig, ax = plt.subplots(figsize=(7, 4))
            ax.plot(data["t"], data["Cd"], label="Cd")
            ax.plot(data["t"], data["Cl"], label="Cl")
            ax.set_xlabel("t (s)")
            ax.set_ylabel("coefficient")
            ax.set_title(f"{self.cfg.case.name}: {name}, Re = {self.cfg.reynolds:.4g}")
            ax.legend()
            paths.append(_save(fig, self.out_dir / f"forces_{name}.png", plt))
        return paths


def oscillation_coefficients(cfg: CaseConfig, body, data, window) -> dict:
    r"""Added-mass and damping coefficients of a body in prescribed oscillation.

    Each force row is the mean over its interval (t_{k−1}, t_k], so it is correlated with the
    mean acceleration over the same interval, ā_k = (v(t_k) − v(t_{k−1}))/(t_k − t_{k−1}),
    exactly, and with the mean velocity (d(t_k) − d(t_{k−1}))/(t_k − t_{k−1}). Along the
    direction e of the amplitude, with the displaced volume V = π D²/4 (per metre in 2D):

    .. math:: C_a = -\frac{\sum_k F_k\cdot e\, ā_k}{ρ V \sum_k ā_k^2}, \qquad
              C_v = -\frac{\sum_k F_k\cdot e\, \bar v_k}{ρ V ω \sum_k \bar v_k^2}

    (Morison's in-phase and quadrature parts; potential flow gives C_a = 1 for a circle and
    C_v = 0). The sums run over the analysis window.
    """
    from fluid.bodies import ramped_oscillation

    t = np.asarray(data["t"], dtype=float)
    t0, t1 = analysis_window(t, window)
    amplitude = np.zeros(cfg.dim)
    amplitude[:2] = body.motion_amplitude
    e = amplitude / np.linalg.norm(amplitude)
    states = [ramped_oscillation(tk, amplitude, body.motion_period, body.motion_ramp_time)
              for tk in t]
    d = np.array([s[0] @ e for s in states])
    v = np.array([s[1] @ e for s in states])
    span = np.diff(t)
    mean_a = np.diff(v) / span
    mean_v = np.diff(d) / span
    force = np.column_stack([data[f"F{a}"] for a in "xyz"[: cfg.dim]])[1:] @ e
    inside = (t[1:] > t0) & (t[1:] <= t1)
    volume = np.pi * body.diameter**2 / 4.0
    if cfg.dim == 3:
        volume *= cfg.water_level
    omega = 2.0 * np.pi / body.motion_period
    rho = cfg.fluid.rho0
    ca = -np.sum(force[inside] * mean_a[inside]) / (rho * volume * np.sum(mean_a[inside] ** 2))
    cv = -np.sum(force[inside] * mean_v[inside]) / (
        rho * volume * omega * np.sum(mean_v[inside] ** 2))
    return {"added_mass_coefficient": float(ca), "damping_coefficient": float(cv),
            "keulegan_carpenter": float(2 * np.pi * np.linalg.norm(amplitude) / body.diameter)}


def write_surface_frame(path: Path, t: float, step: int, particle_position: np.ndarray,
                        normal: np.ndarray, area: np.ndarray, pressure: np.ndarray,
                        force: np.ndarray, offset: float,
                        background_force: np.ndarray | None = None) -> None:
    """Append one frame of body-surface data (see the README, "Body-surface output"). Each
    frame says whether its forces are lumped (attribute ``force_lumped``): a run started
    before format 2 and resumed after it writes a file of format 1 whose later frames are.
    ``background_force`` (the body's total, :meth:`fluid.forces.BodyForces.background_force`)
    is stored with the frame when given."""
    with h5py.File(path, "a") as f:
        if "normal" in f and f.attrs.get("format_version") != SURFACE_FORMAT_VERSION and (
                "mixed_from_time" not in f.attrs):
            f.attrs["mixed_from_time"] = t
            logging.getLogger("sphfsi").warning(
                "%s is of surface format %s: its frames from t = %.6g s on (attribute "
                "force_lumped) hold the lumped forces of format %d", path.name,
                f.attrs.get("format_version"), t, SURFACE_FORMAT_VERSION)
        if "normal" not in f:
            f.attrs["format_version"] = SURFACE_FORMAT_VERSION
            f.attrs["description"] = (
                "Body-surface particles of one body, one group per output time. Static: normal "
                "(outward unit), area (m² in 3D, m per metre in 2D). Per frame: "
                "particle_position (m), surface_position = particle_position + offset·normal "
                "(m, on the body surface), pressure (Pa, Adami extrapolation), force (N, or "
                "N/m in 2D, pressure and viscous: the fluid's force on each surface particle "
                "plus that on the inner body particles nearest to it, so that they add up to "
                "the body's force)."
            )
            f.create_dataset("normal", data=normal)
            f.create_dataset("area", data=area)
            f.attrs["offset_m"] = offset
            f.create_group("frames")
        frames = f["frames"]
        name = f"{len(frames):06d}"
        if len(frames) and frames[f"{len(frames) - 1:06d}"].attrs["time"] >= t:
            return
        g = frames.create_group(name)
        g.attrs["time"] = t
        g.attrs["step"] = step
        g.create_dataset("particle_position", data=particle_position)
        g.create_dataset("surface_position", data=particle_position + offset * normal)
        g.create_dataset("pressure", data=pressure)
        g.create_dataset("force", data=force)
        if background_force is not None:
            g.create_dataset("background_force", data=np.asarray(background_force, dtype=float))
        g.attrs["force_lumped"] = True


def _csv_header_lacks(path: Path, column: str) -> bool:
    """Whether the CSV file exists and its header has no ``column``."""
    if not path.exists():
        return False
    with open(path, encoding="utf-8") as f:
        return column not in f.readline().strip().split(",")


def background_drag_series(t: np.ndarray, fx_background: np.ndarray,
                           window: list[float] | None, dynamic_force: float) -> float | None:
    """The mean of the in-line background force over the rows of ``forces_<body>.csv``
    inside ``window`` (the analysis window of ``cd_mean``, the same rows), over ½ρU²A:
    C_D,b = mean(F_x,b) / (½ρU²A). None without rows there or without a dynamic force."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    values = np.atleast_1d(np.asarray(fx_background, dtype=float))
    if dynamic_force <= 0.0 or t.size == 0:
        return None
    t0, t1 = window if window else (-math.inf, math.inf)
    inside = (t >= t0) & (t <= t1)
    return float(values[inside].mean()) / dynamic_force if inside.any() else None


def background_drag(path: Path, window: list[float] | None, dynamic_force: float
                    ) -> float | None:
    """The mean in-line background force (the ``background_force`` of the body-surface
    frames inside ``window``, all frames without one) over ½ρU²A: the share of the drag
    coefficient that the fluid exchanges with the body through the background pressure and
    that ``cd_mean`` (gauge pressures) leaves out. None without such frames. Runs whose
    ``forces_<body>.csv`` has ``Fx_background`` use :func:`background_drag_series`, its
    every-step mean; a few frames at ``output.interval`` sample a shedding flow's phase (at
    Re 200 the drag's period is near half the case's 0.5 s interval)."""
    if not path.exists() or dynamic_force <= 0.0:
        return None
    _, frames = read_surface_frames(path)
    t0, t1 = window if window else (-math.inf, math.inf)
    values = [f["background_force"][0] for f in frames
              if "background_force" in f and t0 - 1e-9 <= f["time"] <= t1 + 1e-9]
    return float(np.mean(values)) / dynamic_force if values else None


def read_surface_frames(path: Path) -> tuple[dict, list[dict]]:
    """(static data, frames) of a ``body_surface_<name>.h5`` file."""
    with h5py.File(path, "r") as f:
        static = {"normal": f["normal"][...], "area": f["area"][...],
                  "offset_m": float(f.attrs["offset_m"])}
        frames = []
        for name in sorted(f["frames"]):
            g = f["frames"][name]
            frames.append({"time": float(g.attrs["time"]), "step": int(g.attrs["step"]),
                           "force_lumped": bool(g.attrs.get("force_lumped", False)),
                           **{k: g[k][...] for k in g}})
    return static, frames


class PoiseuilleMonitor(Monitor):
    """Start-up Poiseuille flow: the velocity profile against Morris et al.'s series."""

    def __init__(self, cfg: CaseConfig, out_dir: Path, resume_time: float | None,
                 sim: Simulation, surfaces: list[dict]) -> None:
        super().__init__(cfg, out_dir, resume_time)
        self.width = cfg.geometry.tank_size[-1]
        self.force = cfg.flow.body_force[0] if cfg.flow.body_force else 0.0
        self.viscous_time = self.width**2 / cfg.fluid.nu
        self.targets = sorted(cfg.metrics.profile_times)
        self.profile = CsvSeries(out_dir / "poiseuille_profile.csv",
                                 ["t", "t_over_viscous_time", "l2_error_rel", "vx_max_m_s",
                                  "vx_max_exact_m_s"], resume_time=resume_time)
        self._done = sum(1 for f in self.targets
                         if resume_time is not None and f * self.viscous_time <= resume_time)
        self.profiles: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def on_step(self, sim: Simulation) -> None:
        while self._done < len(self.targets) and (
                sim.time >= self.targets[self._done] * self.viscous_time - 1e-12):
            self._record(sim)
            self._done += 1

    def _record(self, sim: Simulation) -> None:
        p = sim.particles
        fluid = p.kind == FLUID
        y = p.position[fluid, -1]
        vx = p.velocity[fluid, 0]
        exact = poiseuille_startup_velocity(y, sim.time, self.force, self.cfg.fluid.nu,
                                            self.width)
        error = relative_l2_error(vx, exact)
        self.profile.append([sim.time, sim.time / self.viscous_time, error, float(vx.max()),
                             float(exact.max())])
        order = np.argsort(y)
        np.savetxt(self.out_dir / f"poiseuille_profile_{self._done}.csv",
                   np.column_stack([y[order], vx[order], exact[order]]), delimiter=",",
                   header="y_m,vx_m_s,vx_exact_m_s", comments="")

    def close(self) -> None:
        super().close()
        self.profile.close()

    def metrics(self, sim: Simulation) -> dict:
        out = super().metrics(sim)
        data = _read_csv(self.out_dir / "poiseuille_profile.csv")
        errors = [] if data is None else [float(e) for e in np.atleast_1d(data["l2_error_rel"])]
        times = [] if data is None else [float(t) for t in np.atleast_1d(
            data["t_over_viscous_time"])]
        out.update({
            "viscous_time_s": self.viscous_time,
            "profile_times_over_viscous_time": times,
            "profile_l2_error_rel": errors,
            "profile_l2_error_max_rel": max(errors) if errors else math.nan,
            "reynolds": self.force * self.width**3 / (8.0 * self.cfg.fluid.nu**2),
        })
        return out

    def plot(self, plt) -> list[Path]:
        paths = super().plot(plt)
        fig, ax = plt.subplots(figsize=(6, 4))
        for i in range(len(self.targets)):
            path = self.out_dir / f"poiseuille_profile_{i}.csv"
            if not path.exists():
                continue
            data = np.genfromtxt(path, delimiter=",", names=True)
            ax.plot(data["y_m"], data["vx_m_s"], ".", ms=2,
                    label=f"SPH t = {self.targets[i]:g} L²/ν")
            ax.plot(data["y_m"], data["vx_exact_m_s"], "k-", lw=0.8)
        ax.set_xlabel("y (m)")
        ax.set_ylabel("vx (m/s)")
        ax.set_title(f"{self.cfg.case.name}: start-up Poiseuille (lines: series)")
        ax.legend(fontsize=8)
        paths.append(_save(fig, self.out_dir / "poiseuille_profiles.png", plt))
        return paths
