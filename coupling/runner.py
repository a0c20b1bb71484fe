"""The fluid workflow of one case: build, run with outputs and checkpoints, summarise.

``run_case`` is what ``sphfsi run`` does for a case without a structure. It owns the output
folder: snapshots at ``output.interval``, CSV series at ``output.series_interval``, checkpoints
at ``checkpoint.interval`` (simulated) or ``checkpoint.wall_interval`` (wall clock) and always at
the end, ``summary.json`` and plots. The Simulation itself knows nothing of files.
"""

from __future__ import annotations

import json
import logging
import math
import signal
import time
from pathlib import Path

import numba
import numpy as np

from coupling.config import CaseConfig, ConfigError
from coupling.monitors import make_monitor
from coupling.output import (
    SnapshotWriter,
    provenance,
    read_checkpoint,
    write_checkpoint,
    write_json,
)
from coupling.progress import Progress
from fluid.bodies import (
    cylinder_bar_2d,
    cylinder_rings_2d,
    ramped_oscillation,
    vertical_cylinder_3d,
)
from fluid.geometry import body_wall_frame, box_wall_frame, build_flow_domain, build_tank
from fluid.open_boundaries import OpenBoundaries
from fluid.particles import FLUID, SPARE, WALL
from fluid.simulation import InstabilityError, SchemeParameters, Simulation

CHECKPOINT_NAME = "checkpoint.h5"


def scheme_from_config(cfg: CaseConfig) -> SchemeParameters:
    """Resolve the case's numerical scheme to numbers."""
    f = cfg.fluid
    gravity = [0.0] * cfg.dim
    gravity[-1] = -f.gravity
    return SchemeParameters(
        dp=f.dp, h=cfg.smoothing_length, rho0=f.rho0, c0=cfg.speed_of_sound, gamma=f.gamma,
        gravity=tuple(gravity), kernel=f.kernel, viscosity=f.viscosity, alpha=f.alpha, nu=f.nu,
        density_diffusion=f.density_diffusion, delta=f.delta, xsph_eps=f.xsph_eps,
        walls=cfg.walls.type, no_slip=cfg.walls.slip == "no_slip",
        integrator=cfg.time.integrator, cfl=cfg.time.cfl, fixed_dt=cfg.time.dt,
        verlet_euler_interval=cfg.time.verlet_euler_interval,
        reorder_interval=cfg.run.reorder_interval,
        max_density_deviation=cfg.guard.max_density_deviation,
        reference_speed=(cfg.max_flow_speed if cfg.is_flow
                         else math.sqrt(2.0 * f.gravity * cfg.water_height)),
        periodic=cfg.periodic,
        body_force=tuple(cfg.flow.body_force) if cfg.is_flow else (),
        body_no_slip=all(b.slip == "no_slip" for _, b in cfg.bodies),
        shifting=f.shifting, shifting_coefficient=f.shifting_coefficient,
        shifting_surface_threshold=cfg.dim - 0.5,
        smagorinsky=f.smagorinsky, blin=f.blin, background_pressure=f.background_pressure,
        two_sided_bodies=any(b.two_sided for _, b in cfg.bodies),
        no_slip_velocity=cfg.walls.no_slip_velocity,
        constant_wall_volume=cfg.walls.constant_volume,
    )


def domain_box(cfg: CaseConfig) -> tuple[np.ndarray, np.ndarray]:
    """The box particles must stay in: the tank with its wall layers, plus headroom above."""
    size = np.asarray(cfg.geometry.tank_size, dtype=float)
    margin = (cfg.wall_layers + 1) * cfg.fluid.dp
    lower = -margin * np.ones(cfg.dim)
    upper = size + margin
    upper[-1] = size[-1] * (1.0 + cfg.geometry.headroom) + margin
    return lower, upper


def body_particle_sets(cfg: CaseConfig) -> list:
    """The boundary particles of each body of a flow case: cylinder rings, and for a
    `cylinder-bar` body (2D) the rings plus the bar's lattice."""
    dp = cfg.fluid.dp
    layers_default = cfg.wall_layers
    top = cfg.body_top
    sets = []
    for name, body in cfg.bodies:
        layers = body.layers or layers_default
        radius = 0.5 * body.diameter
        layers = min(layers, max(1, int(radius / dp)))
        if body.shape == "cylinder-bar":
            if cfg.dim != 2:
                raise ConfigError(
                    f"Key 'bodies.{name}.shape' has value 'cylinder-bar' in a {cfg.dim}D case; "
                    "that shape is available in 2D only.")
            sets.append(cylinder_bar_2d(body.center, radius, dp, layers, body.bar_length,
                                        body.bar_thickness))
        elif cfg.dim == 2:
            sets.append(cylinder_rings_2d(body.center, radius, dp, layers))
        else:
            z_levels = -cfg.wall_layers * dp + dp * (0.5 + np.arange(
                int(np.floor((top + cfg.wall_layers * dp) / dp + 1e-9))))
            sets.append(vertical_cylinder_3d(body.center, radius, dp, layers, z_levels))
    return sets


def build_flow_simulation(cfg: CaseConfig, scheme: SchemeParameters) -> Simulation:
    """Particles, open boundaries and Simulation of a flow case."""
    f = cfg.fluid
    size = np.array(cfg.geometry.tank_size, dtype=float)
    width = cfg.buffer_layers * f.dp
    headroom = cfg.geometry.headroom * size[-1]
    bodies = body_particle_sets(cfg)
    domain = build_flow_domain(
        size, cfg.water_level, f.dp, f.rho0, scheme.c0, f.gravity, cfg.wall_layers, cfg.axes,
        cfg.boundaries.lid, width, bodies, gamma=f.gamma, headroom=headroom,
    )
    open_boundaries = None
    if cfg.boundaries.x == "open":
        open_boundaries = OpenBoundaries(
            inlet_x=0.0, outlet_x=float(size[0]), width=width, mean_speed=cfg.inflow_speed,
            profile=cfg.flow.profile, channel=(0.0, float(size[1])),
            ramp_time=cfg.flow.ramp_time,
            surface_level=cfg.water_level if f.gravity > 0.0 else math.inf,
            impedance_matched=cfg.boundaries.outlet == "impedance",
            perturbation=cfg.flow.perturbation, perturbation_time=cfg.flow.perturbation_time,
        )
        p = domain.particles
        fluid = p.kind == FLUID
        p.velocity[fluid, 0] = open_boundaries.velocity_at(p.position[fluid, 1], 0.0)
    sim = Simulation(domain.particles, scheme, domain.lower, domain.upper,
                     open_boundaries=open_boundaries)
    sim.body_surfaces = domain.body_surfaces
    sim.wall_faces = wall_faces(cfg)
    for body_id, ((_, body), particles) in enumerate(zip(cfg.bodies, bodies, strict=True)):
        if body.two_sided:
            sim.set_two_sided(body_id, particles.side_normal, particles.side_offset)
    if sim.linear_no_slip:
        set_wall_frame(sim, cfg, bodies)
    return sim


def set_wall_frame(sim: Simulation, cfg: CaseConfig, bodies: list) -> None:
    """Each boundary particle's normal and depth for walls.no_slip_velocity = 'linear': the
    walls' from the box of their faces, each body's from its rings. A two-sided body keeps
    Adami's velocity (depth 0): its per-face states would need a frame per face."""
    p = sim.particles
    normal, depth = box_wall_frame(p.position, sim.wall_faces)
    normal[p.kind != WALL] = 0.0
    depth[p.kind != WALL] = 0.0
    for body_id, ((_, body), particles) in enumerate(zip(cfg.bodies, bodies, strict=True)):
        if body.two_sided:
            continue
        members = sim.body_members(body_id)
        normal[members], depth[members] = body_wall_frame(particles, cfg.fluid.dp)
    sim.set_wall_frame(normal, depth)


def build_simulation(cfg: CaseConfig) -> Simulation:
    """Particles and Simulation of a case."""
    if cfg.run.threads > 0:
        numba.set_num_threads(min(cfg.run.threads, numba.config.NUMBA_NUM_THREADS))
    scheme = scheme_from_config(cfg)
    if cfg.is_flow:
        return build_flow_simulation(cfg, scheme)
    g = cfg.geometry
    particles = build_tank(
        np.array(g.tank_size), np.array(g.water_origin), np.array(g.water_size), cfg.fluid.dp,
        cfg.fluid.rho0, scheme.c0, cfg.fluid.gravity, cfg.wall_layers,
        obstacles=[np.array(b) for b in g.obstacles], gamma=cfg.fluid.gamma,
    )
    lower, upper = domain_box(cfg)
    sim = Simulation(particles, scheme, lower, upper)
    sim.wall_faces = wall_faces(cfg)
    if sim.linear_no_slip:
        set_wall_frame(sim, cfg, [])
    return sim


def wall_faces(cfg: CaseConfig) -> list[tuple[int, float, int, float]]:
    """The inner faces of the case's walls as (axis, coordinate, side, below), for
    :attr:`Simulation.wall_faces`: both ends of every axis with walls, except the top of the
    vertical one unless a lid closes it. A flow case's side walls rise to the domain's top; a
    tank's end at the tank's top, so fluid that splashes over one is not in it. A tank's far
    walls stand where its lattice puts them, floor(L/dp)·dp."""
    size = cfg.geometry.tank_size
    last = cfg.dim - 1
    if cfg.is_flow:
        axes, far, top = cfg.axes, [float(x) for x in size], math.inf
    else:
        dp = cfg.fluid.dp
        axes = ("walls",) * cfg.dim
        far = [math.floor(x / dp + 1e-9) * dp for x in size]
        top = far[last]
    faces = []
    for k, kind in enumerate(axes):
        if kind != "walls":
            continue
        faces.append((k, 0.0, -1, math.inf if k == last else top))
        if k < last or cfg.boundaries.lid:
            faces.append((k, far[k], 1, math.inf if k == last else top))
    return faces


def _snapshot_fields(sim: Simulation) -> dict[str, np.ndarray]:
    p = sim.particles
    fields = {
        "position": p.position, "velocity": p.velocity, "density": p.density,
        "pressure": sim.gauge_pressure(), "kind": p.kind, "ident": p.ident,
        "neighbour_count": sim.rates.neighbour_count,
    }
    used = p.kind != SPARE
    if not used.all():
        fields = {k: v[used] for k, v in fields.items()}
    return fields


def _next_time(t: float, interval: float) -> float:
    """The first multiple of ``interval`` strictly after t (with a tolerance for round-off)."""
    if interval <= 0.0:
        return math.inf
    return (math.floor(t / interval + 1e-9) + 1) * interval


def save_checkpoint(sim: Simulation, out_dir: Path, coupler=None) -> None:
    arrays, attrs, extra = sim.checkpoint_state()
    if coupler is not None:
        extra = {**extra, **coupler.checkpoint_extra()}
    write_checkpoint(out_dir / CHECKPOINT_NAME, arrays, attrs, extra)


class PrescribedMotions:
    """Bodies that move as their case prescribes (``bodies.<name>.motion``), set every step."""

    def __init__(self, cfg: CaseConfig, sim: Simulation) -> None:
        self.bodies = [(i, body) for i, (_, body) in enumerate(cfg.bodies)
                       if body.motion != "none"]
        self.reference = {i: sim.particles.position[sim.body_members(i)].copy()
                          for i, _ in self.bodies}
        self.dim = sim.dim

    def kinematics(self, body, t: float):
        amplitude = np.zeros(self.dim)
        amplitude[:2] = body.motion_amplitude
        return ramped_oscillation(t, amplitude, body.motion_period, body.motion_ramp_time)

    def apply(self, sim: Simulation) -> None:
        for i, body in self.bodies:
            d, v, a = self.kinematics(body, sim.time)
            sim.set_body_motion(i, self.reference[i] + d, v, a)

    def resumed(self, sim: Simulation) -> None:
        for i, body in self.bodies:
            d, _, _ = self.kinematics(body, sim.time)
            self.reference[i] = sim.particles.position[sim.body_members(i)] - d


def coupling_hint(cfg: CaseConfig, coupler) -> str:
    """What an explicit two-way run that went unstable should try (the added-mass
    instability of staggered coupling grows with m_a/m = Ca/m* and the window)."""
    st = cfg.structure
    if coupler is None or getattr(coupler, "implicit", True) or st.model == "rigid-fixed" or (
            st.model == "elastic" and st.analysis != "dynamic"):
        return ""
    if st.model == "elastic":
        ratio = f"density ratio ρs/ρf = {st.rho / cfg.fluid.rho0:.3g}"
    else:
        ratio = f"mass ratio m* = {coupler.info.get('mass_ratio', float('nan')):.3g}"
    hint = (f"Also possible with two-way explicit coupling at {ratio} and window "
            f"coupling.interval = {cfg.coupling.interval:g} s: the added-mass instability of "
            "staggered coupling; use coupling.scheme = 'implicit' or a shorter window.")
    if st.model == "elastic" and st.time_integrator == "newmark":
        hint += (" Or the structure's undamped high modes: with structure.time_integrator = "
                 "'newmark' (no numerical damping) the noisy fluid load rings them, and their "
                 "window-mean accelerations enter the wall pressure; use "
                 "structure.time_integrator = 'generalized_alpha' with "
                 "structure.rho_infinity = 0 (cases/pier-lockin).")
    return hint


def make_coupler(cfg: CaseConfig, sim: Simulation, out_dir: Path, resume_time: float | None):
    """The two-way coupling of a case (None for a fluid-only or one-way case)."""
    if not (cfg.coupled and cfg.coupling.mode == "two-way"):
        return None
    from coupling.two_way import ElasticCoupling, RigidSpringCoupling

    st = cfg.structure
    if st.model == "elastic" and st.analysis == "dynamic" and st.time_integrator == "newmark":
        logging.getLogger("sphfsi").warning(
            "two-way elastic coupling with structure.time_integrator = 'newmark' (no numerical "
            "damping): the structure's high modes, which no coupling window resolves, reach the "
            "fluid through the wall velocity and acceleration; 'generalized_alpha' with "
            "structure.rho_infinity = 0 damps them and leaves the low modes (cases/pier-lockin)")
    cls = ElasticCoupling if st.model == "elastic" else RigidSpringCoupling
    return cls(cfg, sim, out_dir, resume_time)


def run_case(cfg: CaseConfig, out_dir: Path, *, resume: bool, log: logging.Logger) -> dict:
    """Run the fluid case into ``out_dir``; returns the summary (also written as JSON)."""
    wall_start = time.perf_counter()
    sim = build_simulation(cfg)
    # At the start: the code a run uses is what it imported, whatever changes while it runs.
    run_provenance = provenance(numba.get_num_threads())
    resume_time = None
    extra = None
    earlier_loop_time = 0.0
    if resume:
        checkpoint = out_dir / CHECKPOINT_NAME
        if not checkpoint.exists():
            raise FileNotFoundError(
                f"--resume: no checkpoint at {checkpoint}; run the case without --resume first."
            )
        arrays, attrs, extra = read_checkpoint(checkpoint)
        sim.restore_state(arrays, attrs, extra)
        resume_time = sim.time
        earlier_loop_time = _earlier_loop_time(out_dir)
        log.info("resuming from %s at t = %.6g s, step %d", checkpoint, sim.time, sim.step_count)
    else:
        log.info("case %s: %d fluid + %d boundary particles, dim %d, dp %g m, h %g m, c0 %g m/s",
                 cfg.case.name, sim.particles.fluid_count, sim.particles.boundary_count,
                 cfg.dim, cfg.fluid.dp, cfg.smoothing_length, sim.scheme.c0)

    monitor = make_monitor(cfg, out_dir, resume_time, sim, sim.body_surfaces)
    coupler = make_coupler(cfg, sim, out_dir, resume_time)
    if coupler is not None and extra is not None:
        coupler.restore_extra(sim, extra)
    motions = PrescribedMotions(cfg, sim) if any(
        b.motion != "none" for _, b in cfg.bodies) else None
    if motions is not None and resume:
        motions.resumed(sim)
    snapshots = SnapshotWriter(out_dir, cfg.dim, resume_time=resume_time) if (
        cfg.output.snapshots) else None
    sim.start()
    if not resume:
        if coupler is not None:
            coupler.start(sim)
        monitor.start(sim)
        monitor.sample(sim)
        monitor.snapshot(sim)
        if snapshots is not None:
            snapshots.write(sim.time, sim.step_count, _snapshot_fields(sim))
    next_snapshot = _next_time(sim.time, cfg.output.interval)
    next_series = _next_time(sim.time, cfg.series_interval)
    next_checkpoint = _next_time(sim.time, cfg.checkpoint.interval)
    last_wall_checkpoint = time.monotonic()
    status, reason, diagnostic = "completed", None, None
    steps_at_start = sim.step_count
    progress = Progress(cfg.time.end, sim.time, particles=sim.particles.count, log=log)
    loop_start = time.perf_counter()

    stop_requested: list[int] = []

    def request_stop(signum, _frame) -> None:
        # Finish the step in progress, so that the checkpoint holds a consistent state.
        stop_requested.append(signum)

    previous_handlers = {
        sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)
    } if _main_thread() else {}

    def on_step(s: Simulation) -> None:
        nonlocal next_snapshot, next_series, next_checkpoint, last_wall_checkpoint
        if stop_requested:
            raise KeyboardInterrupt
        # The loads first, at the state the last rates were evaluated at; then the body moves.
        monitor.on_step(s)
        if coupler is not None:
            coupler.after_step(s)
        if motions is not None:
            motions.apply(s)
        if s.time >= next_series - 1e-12:
            monitor.sample(s)
            next_series = _next_time(s.time, cfg.series_interval)
        if s.time >= next_snapshot - 1e-12:
            monitor.snapshot(s)
            if snapshots is not None:
                snapshots.write(s.time, s.step_count, _snapshot_fields(s))
            next_snapshot = _next_time(s.time, cfg.output.interval)
        wall_due = cfg.checkpoint.wall_interval > 0 and (
            time.monotonic() - last_wall_checkpoint >= cfg.checkpoint.wall_interval
        )
        if s.time >= next_checkpoint - 1e-12 or wall_due:
            save_checkpoint(s, out_dir, coupler)
            next_checkpoint = _next_time(s.time, cfg.checkpoint.interval)
            last_wall_checkpoint = time.monotonic()
        progress.update(s.time, s.step_count)

    try:
        if coupler is not None and getattr(coupler, "implicit", False):
            coupler.advance_to(sim, cfg.time.end, on_step)
        else:
            sim.advance_to(cfg.time.end, on_step)
    except InstabilityError as exc:
        status, reason, diagnostic = "failed", str(exc), exc.diagnostic()
        hint = coupling_hint(cfg, coupler)
        if hint:
            reason = f"{reason} {hint}"
            diagnostic["coupling_hint"] = hint
        log.error("%s", reason)
        log.error("the last checkpoint (if any) is kept in %s", out_dir / CHECKPOINT_NAME)
    except KeyboardInterrupt:
        status, reason = "failed", "interrupted by the user"
        save_checkpoint(sim, out_dir, coupler)
        log.error("interrupted at t = %.6g s; checkpoint written, continue with --resume",
                  sim.time)
    finally:
        progress.close()
        for sig, handler in previous_handlers.items():
            signal.signal(sig, handler)
    loop_time = time.perf_counter() - loop_start

    if status == "completed":
        if snapshots is not None and snapshots.entries and snapshots.entries[-1]["time"] < sim.time:
            snapshots.write(sim.time, sim.step_count, _snapshot_fields(sim))
        monitor.sample(sim)
        save_checkpoint(sim, out_dir, coupler)
    monitor.close()
    metrics = monitor.metrics(sim) if status == "completed" else {}
    if coupler is not None:
        coupler.close()
        if status == "completed":
            # The whole run's loop time: the couplers' own clocks survive resumes too.
            metrics.update(coupler.metrics(out_dir, earlier_loop_time + loop_time))
    steps = sim.step_count - steps_at_start
    n = sim.particles.count
    summary = {
        "status": status,
        "case": cfg.case.name,
        "wall_time_s": time.perf_counter() - wall_start,
        "loop_time_s": loop_time,
        # All the time-loop time the run's steps took, over its resumes: its cost.
        "loop_time_total_s": earlier_loop_time + loop_time,
        "steps": sim.step_count,
        "steps_this_run": steps,
        "simulated_time_s": sim.time,
        "particles": {"fluid": sim.particles.fluid_count,
                      "boundary": sim.particles.boundary_count,
                      "buffer": sim.particles.buffer_count, "total": n},
        "particle_steps_per_s": steps * n / loop_time if loop_time > 0 else math.nan,
        "fluid_particle_steps_per_s": (
            steps * sim.particles.fluid_count / loop_time if loop_time > 0 else math.nan
        ),
        "rate_evaluations_per_step": sim.integrator.evaluations_per_step,
        "neighbour_interactions": sim.interactions,
        "metrics": metrics,
        "config": cfg.to_dict(),
        "provenance": run_provenance,
    }
    if reason is not None:
        summary["reason"] = reason
    if diagnostic is not None:
        summary["diagnostic"] = diagnostic
    if status == "completed" and cfg.output.plots:
        summary["plots"] = [p.name for p in make_plots(monitor)]
    write_json(out_dir / "summary.json", summary)
    return summary


def _earlier_loop_time(out_dir: Path) -> float:
    """The time-loop time of the run being resumed (its summary.json, interrupted or
    completed), so that a resumed run's cost counts every part of it; 0 without one."""
    path = out_dir / "summary.json"
    if not path.exists():
        return 0.0
    try:
        earlier = json.loads(path.read_text())
    except (OSError, ValueError):
        return 0.0
    return float(earlier.get("loop_time_total_s", earlier.get("loop_time_s", 0.0)) or 0.0)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def make_plots(monitor) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return monitor.plot(plt)
