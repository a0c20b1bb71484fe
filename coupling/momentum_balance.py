r"""A control-volume check of a body's force from the flow around it (2D).

For steady flow, the force of the fluid on a body inside a box B is what the fluid's momentum
loses through the box's sides (Newton's second law for the fluid in B less the body):

.. math::
    F_x = -\oint_{\partial B} \left[\rho u_x (u \cdot n) + p\, n_x
          - \mu \left(\nabla u_x \cdot n\right)\right] ds,

with n the box's outward normal (the viscous flux in the gradient form of the momentum
equation that the DFG reference solves, ``structure.flow_reference``). It needs the fluid's
velocity and pressure on the box only, not the body's particles, so it checks the force a run
reports against the flow it has. ``python -m coupling.momentum_balance RUN_DIR`` evaluates it
on the run's ``checkpoint.h5`` (its last state), with the particles' velocity and gauge
pressure Shepard-interpolated (Wendland C2 at the run's h) at points along each side and the
normal derivative from points dp/2 either side. The result is in force coefficients, F over
½ρU²A with the first body's reference speed and area.

Measured on the DFG 2D-1 case at D/20 (docs/runs/dfg-2d-1-rerun, its 8 s state, boxes about
the cylinder's centre of half-width 0.08, 0.10, 0.12 and 0.15 m): 5.667, 5.654, 5.535 and
5.546, where the run's cd_mean is 5.4555 and cd_mean plus cd_background 5.666; the
finite-element field's box of 0.08 m gives 5.580 against its 5.5795. One state's box fluxes
scatter by about ±1.2 % with the box (the particles' noise and the state's own unsteadiness),
so the check ranks forces that differ by more than that. A box whose sides come within 2h of
the body is refused: the interpolation there misses the body's side of the kernel (0.06 m
gave 5.445).

The same command also evaluates the body's force at that state the way a run does
(:func:`checkpoint_body_forces`): the gauge force's coefficient and the background part
(:meth:`fluid.forces.BodyForces.background_force`), with the simulation rebuilt from the run's
recorded command line and its checkpoint. That works for unsteady runs too, where the box's
balance misses the rate of change of the momentum inside it; ``--no-box`` skips the box.
``--write`` records what it printed, with the code's provenance, in the run's
``checkpoint_forces.json`` (read by :mod:`coupling.flow_report`), since the checkpoint itself
is not kept in the repository.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import h5py
import numba
import numpy as np
from scipy.spatial import cKDTree

from coupling.config import ConfigError, load_case
from coupling.flow_monitors import moment_point
from coupling.output import provenance, read_checkpoint
from coupling.runner import CHECKPOINT_NAME, build_simulation
from fluid.forces import BodyForces
from fluid.kernels import wendland_c2_normalisation, wendland_c2_w

#: Points along each side of the box
POINTS_PER_SIDE = 200
#: What ``--write`` records in the run's folder
CHECKPOINT_FORCES_NAME = "checkpoint_forces.json"


def shepard(points: np.ndarray, position: np.ndarray, values: np.ndarray, volume: np.ndarray,
            h: float) -> np.ndarray:
    """Σ_f v_f W(x − x_f) V_f / Σ_f W(x − x_f) V_f at each point (Wendland C2, support 2h);
    ``values`` is (n,) or (n, k)."""
    tree = cKDTree(position)
    alpha = wendland_c2_normalisation(h, 2)
    out = np.zeros((len(points),) + values.shape[1:])
    for i, point in enumerate(points):
        near = tree.query_ball_point(point, 2.0 * h)
        if not near:
            raise ValueError(f"no fluid particle within 2h of the box point {point.tolist()}")
        r = np.linalg.norm(position[near] - point, axis=1) / h
        w = np.array([wendland_c2_w(q, alpha) for q in r]) * volume[near]
        out[i] = np.tensordot(w, values[near], axes=1) / w.sum()
    return out


def box_momentum_flux(position: np.ndarray, velocity: np.ndarray, pressure: np.ndarray,
                      volume: np.ndarray, h: float, nu: float, center: np.ndarray,
                      half_width: float, offset: float,
                      points_per_side: int = POINTS_PER_SIDE) -> dict[str, float]:
    """The box's in-line momentum flux per unit depth and density, split into its convective,
    pressure and viscous parts (see the module docstring), from fluid particles with kinematic
    (over ρ) ``pressure``. ``offset`` is the half-step of the normal derivative."""
    center = np.asarray(center, dtype=float)
    t = ((np.arange(points_per_side) + 0.5) / points_per_side * 2.0 - 1.0) * half_width
    ds = 2.0 * half_width / points_per_side
    fields = np.column_stack([velocity, pressure])
    parts = {"convective": 0.0, "pressure": 0.0, "viscous": 0.0}
    for normal in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)):
        n = np.array(normal)
        side = center + half_width * n + t[:, None] * np.array([-n[1], n[0]])
        on, outer, inner = (shepard(side + k * offset * n, position, fields, volume, h)
                            for k in (0.0, 1.0, -1.0))
        parts["convective"] -= float(np.sum(on[:, 0] * (on[:, :2] @ n))) * ds
        parts["pressure"] -= float(np.sum(on[:, 2] * n[0])) * ds
        parts["viscous"] += nu * float(np.sum((outer[:, 0] - inner[:, 0]) / (2.0 * offset))) * ds
    parts["total"] = parts["convective"] + parts["pressure"] + parts["viscous"]
    return parts


def run_momentum_balance(run_dir: str | Path, half_width: float) -> dict[str, float]:
    """The box check on a 2D run's last state (``checkpoint.h5``) around its first body, in
    force coefficients; with ``cd_mean`` and ``cd_background`` of its summary for comparison."""
    run_dir = Path(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    config = summary["config"]
    fluid = config["fluid"]
    name, body = next(iter(config["bodies"].items()))
    with h5py.File(run_dir / "checkpoint.h5", "r") as f:
        kind, position = f["kind"][...], f["position"][...]
        velocity, pressure = f["velocity"][...], f["pressure"][...]
        mass, density = f["mass"][...], f["density"][...]
    if position.shape[1] != 2:
        raise ValueError(f"{run_dir}: the box check is 2D only, the run is {position.shape[1]}D")
    h = fluid["h_factor"] * fluid["dp"]
    if half_width - 0.5 * body["diameter"] < 2.0 * h:
        raise ValueError(f"--half-width {half_width} m puts the box's sides within 2h = "
                         f"{2 * h:g} m of the body {name!r} (diameter {body['diameter']} m); "
                         f"use at least {0.5 * body['diameter'] + 2 * h:g} m")
    is_fluid = kind == 0
    gauge = (pressure - fluid["background_pressure"]) / fluid["rho0"]
    volume = mass[is_fluid] / density[is_fluid]
    parts = box_momentum_flux(position[is_fluid], velocity[is_fluid], gauge[is_fluid],
                              volume, h, fluid["nu"],
                              np.asarray(body["center"]), half_width, 0.5 * fluid["dp"])
    stats = summary["metrics"]["bodies"][name]
    dynamic = 0.5 * stats["reference_speed_m_s"] ** 2 * stats["reference_area"]
    out = {key: value / dynamic for key, value in parts.items()}
    out["cd_mean"] = stats["cd_mean"]
    if "cd_background" in stats:
        out["cd_mean_plus_background"] = stats["cd_mean"] + stats["cd_background"]
    return out


def checkpoint_body_forces(run_dir: str | Path) -> dict[str, dict[str, float]]:
    """Each body's force coefficients at a run's last state (``checkpoint.h5``), as the run
    computes them: ``cd`` and ``cl`` from the gauge force, ``cd_background`` and
    ``cl_background`` from the part the background pressure makes
    (:meth:`fluid.forces.BodyForces.background_force`), over ½ρU²A of the run's summary.

    The simulation is rebuilt from the command line in the summary's provenance (its case
    directory and ``--set`` overrides); a case whose configuration has since changed is
    refused, naming the first key that differs."""
    from coupling.cli import build_parser

    run_dir = Path(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    args = build_parser().parse_args(summary["provenance"]["argv"][1:])
    cfg = load_case(args.case_dir, args.overrides)
    difference = cfg.recorded_difference(summary["config"])
    if difference:
        raise ConfigError(f"{run_dir}: the case {args.case_dir} no longer builds the run's "
                          f"configuration ({difference})")
    sim = build_simulation(cfg)
    arrays, attrs, extra = read_checkpoint(run_dir / CHECKPOINT_NAME)
    sim.restore_state(arrays, attrs, extra)
    sim.evaluate()
    forces = BodyForces(sim, [moment_point(cfg, b) for _, b in cfg.bodies])
    out = {}
    for i, (name, _) in enumerate(cfg.bodies):
        stats = summary["metrics"]["bodies"][name]
        dynamic = 0.5 * cfg.fluid.rho0 * stats["reference_speed_m_s"] ** 2 * stats[
            "reference_area"]
        _, pressure, viscous = forces.particle_forces(i)
        gauge = (pressure + viscous).sum(axis=0) / dynamic
        background = forces.background_force(i, pressure) / dynamic
        out[name] = {"time_s": sim.time, "cd": float(gauge[0]), "cl": float(gauge[1]),
                     "cd_background": float(background[0]),
                     "cl_background": float(background[1])}
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir")
    parser.add_argument("--half-width", type=float, default=0.08,
                        help="half the box's side, in m, about the first body's centre")
    parser.add_argument("--no-box", action="store_true",
                        help="only the body forces at the state, not the box's balance")
    parser.add_argument("--write", action="store_true",
                        help=f"record the results in RUN_DIR/{CHECKPOINT_FORCES_NAME}")
    args = parser.parse_args(argv)
    record: dict = {}
    if not args.no_box:
        record["box"] = {"half_width_m": args.half_width,
                         **run_momentum_balance(args.run_dir, args.half_width)}
        for key, value in record["box"].items():
            print(f"{key:26s} {value:+.4f}")
    record["bodies"] = checkpoint_body_forces(args.run_dir)
    for name, values in record["bodies"].items():
        for key, value in values.items():
            print(f"{name}.{key:20s} {value:+.4f}")
    if args.write:
        record["provenance"] = provenance(threads=numba.get_num_threads())
        path = Path(args.run_dir) / CHECKPOINT_FORCES_NAME
        path.write_text(json.dumps(record, indent=2) + "\n")
        print(f"written {path}")


if __name__ == "__main__":
    main()
