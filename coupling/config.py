"""The case configuration: ``case.toml`` → frozen dataclasses, validated on load.

Every key, its default, unit and allowed values are declared here, once (the README key
reference is generated from these declarations by ``python -m coupling.docs``). A key given on
the command line with ``--set section.key=value`` is validated exactly as if it were in the file.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from coupling.schema import (
    ConfigError,
    build_section,
    option,
    section_difference,
    section_to_dict,
)

CASE_TYPES = ("dam_break", "hydrostatic", "tank", "flow", "poiseuille")
#: case types whose domain is built by fluid.geometry.build_flow_domain (boundaries per axis)
FLOW_CASE_TYPES = ("flow", "poiseuille")
AXIS_TYPES = ("walls", "periodic", "open")
INTEGRATOR_NAMES = ("beeman", "symplectic", "verlet", "predictor_corrector")
KERNEL_NAMES = ("cubic_spline", "wendland_c2")


@dataclass(frozen=True)
class CaseSection:
    name: str = option("", "Name of the case (defaults to the directory name).")
    type: str = option(
        "tank", "What the case measures: its probes, metrics and plots.", choices=CASE_TYPES
    )
    description: str = option("", "One line on what the case shows.")


@dataclass(frozen=True)
class GeometrySection:
    tank_size: tuple[float, ...] = option(
        [1.0, 0.6],
        "Inner size of the tank: [length, height] in 2D or [length, width, height] in 3D. The "
        "dimension of the case is the length of this array.",
        unit="m", minimum=0.0, exclusive_minimum=True,
    )
    water_origin: tuple[float, ...] = option(
        [0.0, 0.0], "Lower corner of the initial water block (inside the tank).", unit="m"
    )
    water_size: tuple[float, ...] = option(
        [0.4, 0.3], "Size of the initial water block.", unit="m", minimum=0.0,
        exclusive_minimum=True,
    )
    obstacles: tuple[tuple[float, ...], ...] = option(
        [],
        "Solid boxes standing in the tank, each [x0, y0, x1, y1] (2D) or "
        "[x0, y0, z0, x1, y1, z1] (3D), made of wall particles.",
        unit="m",
    )
    headroom: float = option(
        0.5,
        "Free space above the tank top that particles may reach before the run stops, as a "
        "fraction of the tank height (unused under boundaries.lid).",
        minimum=0.0,
    )


@dataclass(frozen=True)
class FluidSection:
    dp: float = option(0.01, "Initial particle spacing.", unit="m", minimum=0.0,
                       exclusive_minimum=True)
    kernel: str = option("cubic_spline", "Smoothing kernel (support 2h).", choices=KERNEL_NAMES)
    h_factor: float = option(1.3, "Smoothing length h = h_factor·dp.", minimum=0.5, maximum=3.0)
    rho0: float = option(1000.0, "Reference density.", unit="kg/m³", minimum=0.0,
                         exclusive_minimum=True)
    c0: float = option(
        0.0, "Speed of sound; 0 sets it to c0_factor·sqrt(g·H_water).", unit="m/s", minimum=0.0
    )
    c0_factor: float = option(
        20.0, "c0 = c0_factor·sqrt(g·H_water) when c0 = 0 (keep c0 ≥ 10·U_max).", minimum=0.0,
        exclusive_minimum=True,
    )
    gamma: float = option(7.0, "Tait exponent γ.", minimum=1.0)
    background_pressure: float = option(
        0.0, "Uniform pressure added to the EOS, keeping a wake's pressure positive (no "
        "tensile voids); outputs report the pressure less it. Use the least a flow needs: it "
        "biases the gauge drag low (dfg-2d-1: -2.7 % at D/20 with 200 Pa, README).",
        unit="Pa", minimum=0.0,
    )
    viscosity: str = option(
        "artificial",
        "Viscosity model: Monaghan artificial, Morris laminar, or laminar plus the SPS "
        "large-eddy model (Dalrymple & Rogers 2006).",
        choices=("artificial", "laminar", "sps"),
    )
    smagorinsky: float = option(0.12, "SPS: Smagorinsky constant C_s (ν_t = (C_s·dp)²|S|).",
                                minimum=0.0)
    blin: float = option(0.0066, "SPS: isotropic-part constant C_I (Blin et al. 2002).",
                         minimum=0.0)
    shifting: str = option(
        "none", "Particle shifting: none, or Lind et al. 2012 (off at a free surface).",
        choices=("none", "lind"),
    )
    shifting_coefficient: float = option(
        2.0, "Shifting coefficient A in δr = −A·h·|v|·Δt·∇C (1–6).", minimum=0.0, maximum=10.0
    )
    alpha: float = option(0.02, "Artificial viscosity coefficient α.", minimum=0.0, maximum=1.0)
    nu: float = option(1.0e-6, "Kinematic viscosity (laminar model).", unit="m²/s", minimum=0.0)
    density_diffusion: str = option(
        "fourtakas", "Density diffusion: none, Molteni & Colagrossi 2009, Fourtakas et al. 2019.",
        choices=("none", "molteni", "fourtakas"),
    )
    delta: float = option(0.1, "Density-diffusion coefficient δ.", minimum=0.0, maximum=1.0)
    xsph_eps: float = option(0.0, "XSPH coefficient ε (0 disables XSPH).", minimum=0.0,
                             maximum=1.0)
    gravity: float = option(9.81, "Gravity, acting along −z (the last axis).", unit="m/s²",
                            minimum=0.0)


@dataclass(frozen=True)
class WallsSection:
    type: str = option(
        "adami", "Wall boundary: Adami et al. 2012 (pressure extrapolated) or DBC.",
        choices=("adami", "dbc"),
    )
    layers: int = option(0, "Layers of wall particles; 0 fills the kernel support.", minimum=0,
                         maximum=10)
    slip: str = option(
        "free_slip", "Velocity the viscous term sees at Adami walls.",
        choices=("free_slip", "no_slip"),
    )
    no_slip_velocity: str = option(
        "adami", "How Adami walls and no-slip bodies extend the fluid velocity for the viscous "
        "term: 'adami', 2 v_w minus the fluid's Shepard mean (Adami et al. 2012), or "
        "'linear', that difference scaled by the particle's depth over the fluid mean's "
        "distance from the surface, exact for a linear shear profile (Morris et al. 1997's "
        "ratio per wall particle).",
        choices=("adami", "linear"),
    )
    constant_volume: bool = option(
        False, "Adami walls and bodies keep the volume dp^dim of their lattice: each boundary "
        "particle's mass follows its extrapolated density, where with a fixed mass its volume "
        "m/rho_w shrinks under pressure and the pressure force on it with it (1.2 % of the DFG "
        "pressure drag at c0 = 10 U_max in a static check; in the DFG runs the flow makes up "
        "for it, and cD moves by under 0.2 %). Adami walls and one-sided bodies only.",
    )


@dataclass(frozen=True)
class TimeSection:
    end: float = option(1.0, "Physical end time.", unit="s", minimum=0.0, exclusive_minimum=True)
    integrator: str = option("symplectic", "Time integrator.", choices=INTEGRATOR_NAMES)
    cfl: float = option(0.2, "Courant number of the variable time step.", minimum=0.0,
                        exclusive_minimum=True, maximum=2.0)
    dt: float = option(0.0, "Fixed time step; 0 uses the variable step.", unit="s", minimum=0.0)
    verlet_euler_interval: int = option(
        40, "Verlet: an Euler step every this many steps (N_s).", minimum=1
    )


@dataclass(frozen=True)
class OutputSection:
    interval: float = option(0.05, "Interval between particle snapshots.", unit="s",
                             minimum=0.0, exclusive_minimum=True)
    series_interval: float = option(
        0.0, "Interval between rows of the CSV time series; 0 means interval/10.", unit="s",
        minimum=0.0,
    )
    snapshots: bool = option(True, "Write particle snapshots (HDF5 + XDMF).")
    plots: bool = option(True, "Write PNG plots at the end.")
    probes: tuple[tuple[float, ...], ...] = option(
        [], "Points where pressure is sampled (SPH interpolation) into probes.csv.", unit="m"
    )


@dataclass(frozen=True)
class CheckpointSection:
    interval: float = option(
        0.0, "Simulated time between checkpoints; 0 writes one only at the end.", unit="s",
        minimum=0.0,
    )
    wall_interval: float = option(
        600.0, "Wall-clock time between checkpoints; 0 disables.", unit="s", minimum=0.0
    )


@dataclass(frozen=True)
class GuardSection:
    max_density_deviation: float = option(
        0.2, "Stop when any fluid |ρ/ρ0 − 1| exceeds this.", minimum=0.0, exclusive_minimum=True
    )


@dataclass(frozen=True)
class MetricsSection:
    settle_time: float = option(
        1.0, "Hydrostatic: speeds are judged only after this settling time.", unit="s",
        minimum=0.0,
    )
    average_window: float = option(
        0.5, "Hydrostatic: the bottom pressure is averaged over this final window.", unit="s",
        minimum=0.0,
    )
    front_t_max: float = option(
        3.0, "Dam break: the surge front is compared with Martin & Moyce for T ≤ this.",
        minimum=0.0, exclusive_minimum=True,
    )
    analysis_window: tuple[float, ...] = option(
        [],
        "Flow: [t0, t1], the window for mean Cd, Cl statistics and the Strouhal number; empty "
        "uses the last half of the run.",
        unit="s", minimum=0.0,
    )
    profile_times: tuple[float, ...] = option(
        [0.1, 0.5, 1.0],
        "Poiseuille: times, as fractions of the viscous time L²/ν, at which the velocity "
        "profile is compared with the series solution.",
        minimum=0.0, exclusive_minimum=True,
    )


@dataclass(frozen=True)
class BoundariesSection:
    x: str = option("walls", "Along x: walls on both sides, periodic, or open (inflow at x = 0, "
                    "outflow at x = length).", choices=AXIS_TYPES)
    y: str = option("walls", "Along y: walls or periodic (in 2D y is vertical).",
                    choices=("walls", "periodic"))
    z: str = option("walls", "Along z (3D): walls or periodic.", choices=("walls", "periodic"))
    lid: bool = option(False, "A wall above the top of the domain (a closed channel); "
                       "otherwise the top is a free surface.")
    buffer_layers: int = option(
        0, "Particle layers in each open-boundary buffer; 0 fills the kernel support.",
        minimum=0, maximum=20,
    )
    outlet: str = option(
        "impedance",
        "Outlet pressure: the reference pressure plus ρ0·c0·(ū_out − ū_in), which lets plane "
        "acoustic waves leave (impedance), or the fixed reference pressure (pressure; "
        "reflects them).",
        choices=("impedance", "pressure"),
    )


@dataclass(frozen=True)
class FlowSection:
    velocity: float = option(0.0, "Mean inflow speed U (for a parabolic profile the maximum is "
                             "1.5·U).", unit="m/s", minimum=0.0)
    reynolds: float = option(
        0.0, "If > 0, sets the inflow speed U = Re·ν/L from fluid.nu and the reference length "
        "(the first body's diameter), overriding flow.velocity.", minimum=0.0,
    )
    reference_length: float = option(
        0.0, "Length L of the Reynolds number; 0 uses the first body's diameter.", unit="m",
        minimum=0.0,
    )
    profile: str = option("uniform", "Inflow profile.", choices=("uniform", "parabolic"))
    ramp_time: float = option(
        0.0, "The inflow speeds up from rest as (1 − cos(πt/T))/2 over this time.", unit="s",
        minimum=0.0,
    )
    body_force: tuple[float, ...] = option(
        [], "A driving acceleration added to gravity, one entry per axis (e.g. Poiseuille).",
        unit="m/s²",
    )
    perturbation: float = option(
        0.0, "A transverse inflow velocity ε·U·sin(πt/T) for t < flow.perturbation_time, which "
        "breaks the symmetry so that vortex shedding starts sooner; 0 disables.",
        minimum=0.0, maximum=1.0,
    )
    perturbation_time: float = option(
        0.0, "Duration T of the transverse perturbation.", unit="s", minimum=0.0,
    )
    c0_factor: float = option(
        10.0, "c0 = c0_factor·U_max when fluid.c0 = 0 (with gravity, at least "
        "fluid.c0_factor·sqrt(g·H) too).", minimum=0.0, exclusive_minimum=True,
    )


BODY_SHAPES = ("cylinder", "cylinder-bar")


@dataclass(frozen=True)
class BodySection:
    shape: str = option(
        "cylinder", "Body shape: `cylinder`, a circular cylinder (vertical in 3D); "
        "`cylinder-bar` (2D), the cylinder with a rectangular bar behind it (+x) on its "
        "centre line, as in Turek & Hron (2006).", choices=BODY_SHAPES)
    center: tuple[float, ...] = option(
        [0.5, 0.5], "Centre: [x, y] (2D) or the axis position [x, y] (3D).", unit="m"
    )
    diameter: float = option(0.1, "Diameter D.", unit="m", minimum=0.0, exclusive_minimum=True)
    bar_length: float = option(
        0.0, "cylinder-bar: length of the bar, from the cylinder's downstream point x = cx + D/2 "
        "to its tip (at cx + D/2 + bar_length); must be > 0 for that shape.", unit="m",
        minimum=0.0,
    )
    bar_thickness: float = option(
        0.0, "cylinder-bar: thickness t of the bar, centred on y = cy; 0 < t < D, and "
        "t ≥ 1.5·fluid.dp so that it has at least two rows of particles.", unit="m",
        minimum=0.0,
    )
    layers: int = option(0, "Rings of body particles; 0 fills the kernel support.", minimum=0,
                         maximum=20)
    slip: str = option("no_slip", "Velocity the viscous term sees at the body surface.",
                       choices=("no_slip", "free_slip"))
    two_sided: bool = option(
        False, "Give each body particle a wall state per face, extrapolated from the fluid on "
        "that face's side only, so that a body thinner than twice the kernel support (the "
        "cylinder-bar's bar) does not mix the pressures of its two faces. Adami walls only; "
        "it costs a second wall extrapolation over the body's particles.")
    moment_point: tuple[float, ...] = option(
        [], "Point the moment is taken about; empty uses the centre (2D) or the axis at the "
        "bed (3D).", unit="m",
    )
    reference_area: float = option(
        0.0, "Area of the force coefficients; 0 uses D (2D, per unit length) or D times the "
        "water depth (3D).", unit="m² (m in 2D)", minimum=0.0,
    )
    reference_speed: float = option(
        0.0, "Speed of the force coefficients; 0 uses the mean inflow speed U.", unit="m/s",
        minimum=0.0,
    )
    strip_axis: str = option(
        "x", "Axis along which `strip_edges` cut the body into strips: `x`, `y`, or `z` (3D: "
        "the pier's sectional load against depth).", choices=("x", "y", "z"))
    strip_edges: tuple[float, ...] = option(
        [], "Edges along `strip_axis` (increasing, at least two) of strips whose force "
        "(pressure + viscous; N, N/m in 2D) is written at each force sample, as the same "
        "interval mean as `forces_<body>.csv`, to `output/forces_<body>_strips.csv`: columns "
        "t, s0_Fx, s0_Fy (, s0_Fz), s1_Fx, ... A body particle belongs to the strip holding "
        "its position at the start of the run (or of its resume), one outside the edges to "
        "none. Empty writes no file and costs "
        "nothing.", unit="m")
    motion: str = option(
        "none", "Prescribed motion: `none` (fixed, or moved by the coupling), `oscillation` "
        "(d = A r(t) sin(2 pi t / T), r a (1 - cos)/2 ramp over motion_ramp_time).",
        choices=("none", "oscillation"),
    )
    motion_amplitude: tuple[float, ...] = option(
        [0.0, 0.0], "Amplitude vector A of the oscillation ([x, y]; horizontal in 3D).", unit="m"
    )
    motion_period: float = option(1.0, "Period T of the oscillation.", unit="s", minimum=0.0,
                                  exclusive_minimum=True)
    motion_ramp_time: float = option(1.0, "Duration of the ramp-up of the oscillation.",
                                     unit="s", minimum=0.0)


COUPLING_MODES = ("none", "one-way", "two-way")


@dataclass(frozen=True)
class CouplingSection:
    mode: str = option(
        "one-way", "How the fluid and the [structure] exchange data: `one-way` (the fluid runs, "
        "its interface history is stored, then the structure is solved under it, as in the "
        "paper), `two-way` (the body's motion is fed back into the fluid every window), "
        "`none` (fluid only). Used only by cases with both a fluid and a [structure].",
        choices=COUPLING_MODES,
    )
    body: str = option("", "The [bodies.<name>] that is the structure; empty: the first body.")
    interval: float = option(
        0.0, "Storage interval of the interface history (one-way; each frame is the mean load "
        "over its interval) and the coupling window (two-way). 0: output.series_interval, "
        "except for a two-way rigid-spring, where 0 makes every fluid step a window.",
        unit="s", minimum=0.0,
    )
    origin: tuple[float, ...] = option(
        [], "Fluid coordinates of the structure's origin (its base centre); empty: the body's "
        "centre, at the bed (z = 0) in 3D.", unit="m",
    )
    scheme: str = option(
        "explicit", "Two-way scheme: `explicit` (staggered, one pass per window) or `implicit` "
        "(the window repeated, fluid and structure restored from in-memory checkpoints, with "
        "Aitken relaxation until the interface displacement converges; for low mass ratios, "
        "where explicit coupling is unstable; rigid-spring, or elastic with "
        "structure.analysis = 'dynamic').",
        choices=("explicit", "implicit"),
    )
    max_iterations: int = option(20, "Implicit scheme: iterations per window at most.",
                                 minimum=1)
    tolerance: float = option(
        1e-4, "Implicit scheme: converged when |d_structure − d_guess| < tolerance · "
        "|d_structure| (with a floor of 1e-9 D).", minimum=0.0, exclusive_minimum=True)
    relaxation: float = option(
        0.5, "Implicit scheme: the first relaxation factor (Aitken then adapts it). Two-way "
        "elastic with structure.analysis = 'static' (quasi-static, for steady benchmarks): the "
        "fixed fraction ω of each window's static correction, u += ω (K⁻¹F − u); the "
        "relaxation time is coupling.interval / ω.", minimum=0.0, exclusive_minimum=True,
        maximum=1.0)


@dataclass(frozen=True)
class RunSection:
    threads: int = option(0, "Numba threads; 0 uses all cores.", minimum=0)
    reorder_interval: int = option(
        20, "Sort particles by cell every this many steps (memory locality); 0 never.", minimum=0
    )


SECTIONS: dict[str, type] = {
    "case": CaseSection,
    "geometry": GeometrySection,
    "fluid": FluidSection,
    "walls": WallsSection,
    "time": TimeSection,
    "output": OutputSection,
    "checkpoint": CheckpointSection,
    "guard": GuardSection,
    "metrics": MetricsSection,
    "run": RunSection,
    "boundaries": BoundariesSection,
    "flow": FlowSection,
    "coupling": CouplingSection,
}
OPTIONAL_SECTIONS = ("structure", "bodies")


@dataclass(frozen=True)
class CaseConfig:
    """A validated case: one attribute per ``case.toml`` section."""

    case: CaseSection
    geometry: GeometrySection
    fluid: FluidSection
    walls: WallsSection
    time: TimeSection
    output: OutputSection
    checkpoint: CheckpointSection
    guard: GuardSection
    metrics: MetricsSection
    run: RunSection
    boundaries: BoundariesSection
    flow: FlowSection
    coupling: CouplingSection
    structure: Any = None
    #: (name, BodySection) pairs, from the [bodies.<name>] tables in the file's order
    bodies: tuple[tuple[str, BodySection], ...] = ()
    case_dir: Path | None = None
    sections_given: tuple[str, ...] = ()

    @property
    def is_flow(self) -> bool:
        """A flow domain (boundaries per axis, bodies) rather than a tank."""
        return self.case.type in FLOW_CASE_TYPES

    @property
    def axes(self) -> tuple[str, ...]:
        b = self.boundaries
        return (b.x, b.y, b.z)[: self.dim]

    @property
    def periodic(self) -> tuple[bool, ...]:
        return tuple(a == "periodic" for a in self.axes) if self.is_flow else (False,) * self.dim

    @property
    def water_level(self) -> float:
        return self.geometry.water_origin[-1] + self.geometry.water_size[-1]

    @property
    def body_top(self) -> float:
        """Where a body standing on the bed ends: in the lid's outer wall layer (the floor's
        and the lid's particles inside it give way to its own), or, under a free surface, at
        the top of the headroom."""
        height = self.geometry.tank_size[-1]
        if self.boundaries.lid:
            return height + self.wall_layers * self.fluid.dp
        return height * (1.0 + self.geometry.headroom)

    @property
    def reference_length(self) -> float:
        if self.flow.reference_length > 0.0:
            return self.flow.reference_length
        if self.bodies:
            return self.bodies[0][1].diameter
        return 0.0

    @property
    def inflow_speed(self) -> float:
        """Mean inflow speed U (m/s), from flow.reynolds when it is set."""
        if self.flow.reynolds > 0.0:
            return self.flow.reynolds * self.fluid.nu / self.reference_length
        return self.flow.velocity

    @property
    def reynolds(self) -> float:
        length = self.reference_length
        if length <= 0.0 or self.fluid.nu <= 0.0:
            return math.nan
        return self.inflow_speed * length / self.fluid.nu

    @property
    def max_flow_speed(self) -> float:
        """The largest speed the flow is expected to reach: 1.5 U for a parabolic inflow, and
        for a driven channel without inflow the Poiseuille maximum F·L²/(8ν)."""
        u = self.inflow_speed * (1.5 if self.flow.profile == "parabolic" else 1.0)
        if self.flow.body_force and self.fluid.nu > 0.0:
            force = max(abs(f) for f in self.flow.body_force)
            width = self.geometry.tank_size[-1]
            u = max(u, force * width * width / (8.0 * self.fluid.nu))
        return u

    @property
    def buffer_layers(self) -> int:
        if self.boundaries.buffer_layers > 0:
            return self.boundaries.buffer_layers
        return self.wall_layers

    @property
    def has_fluid(self) -> bool:
        """A case with a fluid: it names [fluid] or [geometry], or has no [structure]."""
        given = set(self.sections_given)
        return bool(given & {"fluid", "geometry"}) or self.structure is None

    @property
    def coupled(self) -> bool:
        """A fluid and a [structure] that exchange data (coupling.mode is not `none`)."""
        return self.has_fluid and self.structure is not None and self.coupling.mode != "none"

    @property
    def coupled_body(self) -> tuple[int, str, BodySection]:
        """(body_id, name, section) of the body that is the structure."""
        for i, (name, body) in enumerate(self.bodies):
            if name == self.coupling.body or not self.coupling.body:
                return i, name, body
        raise ConfigError(f"Key 'coupling.body' has value {self.coupling.body!r}; the bodies are "
                          f"{', '.join(n for n, _ in self.bodies) or '(none)'}.")

    @property
    def coupling_interval(self) -> float:
        return self.coupling.interval or self.series_interval

    @property
    def interface_axis(self) -> tuple[float, float, float] | None:
        """The side of the structure's origin whose particles load it (see
        :class:`coupling.recorder.InterfaceRecorder`): the elastic member's axis, +z for any 3D
        body (nothing below the bed), None (every particle) for a 2D rigid body."""
        if self.structure is not None and self.structure.model == "elastic":
            return self.structure.axis
        return (0.0, 0.0, 1.0) if self.dim == 3 else None

    @property
    def structure_origin(self) -> tuple[float, float, float]:
        """Fluid coordinates of the structure's base centre."""
        if self.coupling.origin:
            origin = list(self.coupling.origin) + [0.0] * (3 - len(self.coupling.origin))
            return tuple(float(v) for v in origin)
        _, _, body = self.coupled_body
        if body.shape == "cylinder-bar":
            return (bar_root_x(body), float(body.center[1]), 0.0)
        return (float(body.center[0]), float(body.center[1]), 0.0)

    @property
    def dim(self) -> int:
        return len(self.geometry.tank_size)

    @property
    def smoothing_length(self) -> float:
        return self.fluid.h_factor * self.fluid.dp

    @property
    def water_height(self) -> float:
        return self.geometry.water_size[-1]

    @property
    def speed_of_sound(self) -> float:
        if self.fluid.c0 > 0.0:
            return self.fluid.c0
        gravity_wave = self.fluid.c0_factor * math.sqrt(self.fluid.gravity * self.water_height)
        if self.is_flow:
            return max(self.flow.c0_factor * self.max_flow_speed, gravity_wave)
        return gravity_wave

    @property
    def wall_layers(self) -> int:
        if self.walls.layers > 0:
            return self.walls.layers
        return int(math.ceil(2.0 * self.smoothing_length / self.fluid.dp))

    @property
    def series_interval(self) -> float:
        return self.output.series_interval or self.output.interval / 10.0

    def to_dict(self) -> dict:
        out = {name: section_to_dict(getattr(self, name)) for name in SECTIONS}
        if self.structure is not None:
            out["structure"] = section_to_dict(self.structure)
        if self.bodies:
            out["bodies"] = {name: section_to_dict(body) for name, body in self.bodies}
        return out

    def recorded_difference(self, recorded: dict) -> str | None:
        """The first key in which a run's recorded configuration (its summary.json ``config``,
        :meth:`to_dict` read back) differs from this one, as ``"section.key: recorded vs
        now"``; None when the two would run the same case. Keys and sections added to the
        schema after the run count as equal where they hold their defaults
        (:func:`coupling.schema.section_difference`)."""
        for name in SECTIONS:
            found = section_difference(recorded.get(name, {}), getattr(self, name), name)
            if found:
                return found
        if (self.structure is None) != ("structure" not in recorded):
            return "structure: present in only one of the two"
        if self.structure is not None:
            found = section_difference(recorded["structure"], self.structure, "structure")
            if found:
                return found
        bodies = recorded.get("bodies", {})
        if [name for name, _ in self.bodies] != list(bodies):
            return f"bodies: {list(bodies)} recorded, {[n for n, _ in self.bodies]} now"
        for name, body in self.bodies:
            found = section_difference(bodies[name], body, f"bodies.{name}")
            if found:
                return found
        unknown = set(recorded) - set(SECTIONS) - {"structure", "bodies"}
        return f"{sorted(unknown)[0]}: recorded, no longer a section" if unknown else None


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``section.key=value``; the value is read as a TOML value, else as a string."""
    if "=" not in text:
        raise ConfigError(f"--set expects section.key=value, got {text!r}.")
    key, raw = text.split("=", 1)
    path = [p for p in key.strip().split(".") if p]
    if len(path) < 2:
        raise ConfigError(
            f"--set key {key!r} must name a section and a key, for example time.end=0.5."
        )
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return path, value


def apply_overrides(table: dict, overrides: list[str]) -> dict:
    """Return a copy of the TOML table with ``--set`` overrides applied."""
    import copy

    table = copy.deepcopy(table)
    for text in overrides:
        path, value = parse_override(text)
        node = table
        for part in path[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"--set {text!r}: '{part}' is a key, not a section.")
            node = child
        node[path[-1]] = value
    return table


def load_case(case_dir: Path | str, overrides: list[str] | None = None) -> CaseConfig:
    """Read ``case_dir/case.toml``, apply ``--set`` overrides, validate, and resolve defaults."""
    case_dir = Path(case_dir)
    path = case_dir / "case.toml"
    if not path.is_file():
        raise ConfigError(f"No case.toml in '{case_dir}': a case directory must contain one.")
    try:
        table = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path} is not valid TOML: {exc}.") from None
    table = apply_overrides(table, overrides or [])
    return config_from_table(table, case_dir)


def config_from_table(table: dict, case_dir: Path | None = None) -> CaseConfig:
    """Validate a parsed case table into a :class:`CaseConfig`."""
    allowed = set(SECTIONS) | set(OPTIONAL_SECTIONS)
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(
            f"Unknown section [{unknown[0]}] in case.toml. The sections allowed are: "
            f"{', '.join(sorted(allowed))}."
        )
    for name, value in table.items():
        if not isinstance(value, dict):
            raise ConfigError(f"'{name}' must be a section ([{name}]), got the value {value!r}.")
    sections = {name: build_section(cls, table.get(name), name) for name, cls in SECTIONS.items()}
    structure = None
    if "structure" in table:
        from coupling.structure_config import StructureConfig

        structure = build_section(StructureConfig, table["structure"], "structure")
    bodies = []
    for name, body in table.get("bodies", {}).items():
        if not isinstance(body, dict):
            raise ConfigError(
                f"'bodies.{name}' must be a table ([bodies.{name}]) describing one body, got "
                f"the value {body!r}."
            )
        bodies.append((name, build_section(BodySection, body, f"bodies.{name}")))
    cfg = CaseConfig(**sections, structure=structure, bodies=tuple(bodies), case_dir=case_dir,
                     sections_given=tuple(sorted(table)))
    if not cfg.case.name and case_dir is not None:
        cfg = replace(cfg, case=replace(cfg.case, name=case_dir.resolve().name))
    if cfg.has_fluid:
        check_geometry(cfg)
        check_flow(cfg)
        if cfg.walls.no_slip_velocity != "adami" and cfg.walls.type != "adami":
            raise ConfigError(
                f"Key 'walls.no_slip_velocity' has value {cfg.walls.no_slip_velocity!r}, but "
                f"walls.type = {cfg.walls.type!r}: the no-slip velocity is how Adami walls "
                "extend the fluid's; with DBC walls leave it 'adami' (the default).")
        if cfg.walls.constant_volume:
            two_sided = [name for name, body in cfg.bodies if body.two_sided]
            if cfg.walls.type != "adami" or two_sided:
                raise ConfigError(
                    "Key 'walls.constant_volume' has value true, but "
                    + (f"walls.type = {cfg.walls.type!r}" if cfg.walls.type != "adami" else
                       f"the bodies {two_sided} are two-sided")
                    + ": a constant volume needs Adami walls (their density is extrapolated) "
                    "and one-sided bodies (one state per particle); leave it false there.")
    if cfg.coupled:
        check_coupling(cfg, table.get("structure", {}))
    return cfg


def check_coupling(cfg: CaseConfig, structure_table: dict) -> None:
    """A coupled case: a body that is the structure, and a structure that matches it."""
    st = cfg.structure
    if not cfg.bodies:
        raise ConfigError(
            f"Key 'coupling.mode' has value {cfg.coupling.mode!r} and the case has a [structure], "
            "but no [bodies.<name>]: the fluid needs the body that the structure is. Add one, or "
            "set coupling.mode = 'none'.")
    _, name, body = cfg.coupled_body
    if abs(st.diameter - body.diameter) > 1e-9 * body.diameter:
        raise ConfigError(
            f"Key 'structure.diameter' has value {st.diameter}; it must equal the diameter of "
            f"the coupled body, bodies.{name}.diameter = {body.diameter}.")
    if cfg.coupling.origin and len(cfg.coupling.origin) != cfg.dim:
        raise ConfigError(f"Key 'coupling.origin' has value {list(cfg.coupling.origin)}; it must "
                          f"have {cfg.dim} entries or be empty.")
    load_type = structure_table.get("load", {}).get("type", "none")
    if load_type != "none":
        raise ConfigError(
            f"Key 'structure.load.type' has value {load_type!r}; in a coupled case the fluid "
            "gives the load: leave [structure.load] out, or give type = 'none' (its gravity "
            "key still adds self-weight).")
    if cfg.coupling.scheme == "implicit" and st.model == "rigid-fixed":
        raise ConfigError(
            "Key 'coupling.scheme' has value 'implicit' with structure.model = 'rigid-fixed'; "
            "a fixed body has no motion to iterate on: use 'explicit', or 'rigid-spring' or "
            "'elastic'.")
    if cfg.coupling.scheme == "implicit" and st.model == "elastic" and st.analysis != "dynamic":
        raise ConfigError(
            f"Key 'coupling.scheme' has value 'implicit' with structure.analysis = "
            f"{st.analysis!r}; the implicit scheme iterates the dynamic step: use "
            "structure.analysis = 'dynamic' (the quasi-static analysis is already a relaxed "
            "fixed-point iteration over the windows).")
    if st.model == "rigid-spring":
        st.check_rigid_spring()
        if cfg.dim != 2:
            raise ConfigError(
                "Key 'structure.model' has value 'rigid-spring' in a 3D case; the "
                "mass-spring-damper cylinder is available in 2D (per metre of span).")
        if st.reduced_velocity > 0.0 and cfg.inflow_speed <= 0.0:
            raise ConfigError("Key 'structure.reduced_velocity' needs an inflow speed (flow."
                              "velocity or flow.reynolds) to set f_N = U / (U* D).")
    if st.model == "elastic" and st.geometry == "bar":
        _check_bar_coupling(cfg, name, body)
    elif st.model == "elastic":
        if cfg.dim != 3:
            raise ConfigError(
                "Key 'structure.model' has value 'elastic' in a 2D fluid case; the dolfinx "
                "pier is 3D: use a 3D case, or structure.model = 'rigid-spring' or "
                "'rigid-fixed'.")
        level = cfg.water_level
        if abs(st.still_water_level - level) > 1e-9 * max(level, 1.0):
            raise ConfigError(
                f"Key 'structure.still_water_level' has value {st.still_water_level}; it must "
                f"be the fluid's water level, {level:g} m (geometry.water_origin + water_size), "
                "so that the wetted surface is where the fluid loads it.")
        # The load goes onto the whole lateral surface (coupling.structure_stage.LateralSurface),
        # interpolated from the body's particles: above their top there are none to take it from.
        origin_z = cfg.structure_origin[2]
        if origin_z + st.length > cfg.body_top + 1e-9 * st.length:
            raise ConfigError(
                f"Key 'structure.length' has value {st.length}; the coupled body's particles "
                f"end at z = {cfg.body_top:g} m (the tank's top with its headroom), so the "
                f"pier, from z = {origin_z:g} m, must be at most {cfg.body_top - origin_z:g} m "
                "long: above that its dry surface has no particles to take the fluid's load "
                "from. Make the tank taller or the pier shorter.")


def bar_root_x(body: BodySection) -> float:
    """x where the bar of a `cylinder-bar` body leaves its cylinder: cx + sqrt(R² − (t/2)²)."""
    radius = 0.5 * body.diameter
    return float(body.center[0] + math.sqrt(radius**2 - (0.5 * body.bar_thickness) ** 2))


def _check_bar_coupling(cfg: CaseConfig, name: str, body: BodySection) -> None:
    """The elastic bar is the flag of a 2D `cylinder-bar` body, of the same size."""
    st = cfg.structure
    if cfg.dim != 2 or body.shape != "cylinder-bar":
        raise ConfigError(
            f"Key 'structure.geometry' has value 'bar'; it couples to a 2D body of shape "
            f"'cylinder-bar', but bodies.{name}.shape = {body.shape!r} in a {cfg.dim}D case.")
    free = 0.5 * body.diameter + body.bar_length - (bar_root_x(body) - body.center[0])
    if abs(st.length - free) > 1e-6 * free:
        raise ConfigError(
            f"Key 'structure.length' has value {st.length}; it must be the bar's free length "
            f"from where it leaves the cylinder to its tip, {free:.6f} m (bodies.{name}: "
            "R + bar_length - sqrt(R^2 - (bar_thickness/2)^2)).")
    if abs(st.thickness - body.bar_thickness) > 1e-9:
        raise ConfigError(
            f"Key 'structure.thickness' has value {st.thickness}; it must equal "
            f"bodies.{name}.bar_thickness = {body.bar_thickness}.")


def check_flow(cfg: CaseConfig) -> None:
    """Reject flow set-ups that cannot work: open or periodic axes in a tank case, a period
    that the lattice cannot tile, bodies outside the domain, a Reynolds number without a
    length."""
    g = cfg.geometry
    dp = cfg.fluid.dp
    if not cfg.is_flow:
        if cfg.bodies:
            raise ConfigError(
                f"[bodies] needs a flow case: case.type is {cfg.case.type!r}; use "
                f"case.type = 'flow' (allowed with bodies: {', '.join(FLOW_CASE_TYPES)})."
            )
        if cfg.boundaries.lid:
            raise ConfigError(
                f"Key 'boundaries.lid' is true, but case.type is {cfg.case.type!r}, whose tank "
                f"is open at the top; a lid needs a flow case ({', '.join(FLOW_CASE_TYPES)})."
            )
        return
    if cfg.boundaries.lid:
        vertical = "xyz"[cfg.dim - 1]
        if cfg.axes[-1] != "walls":
            raise ConfigError(
                f"Key 'boundaries.lid' is true, but boundaries.{vertical} is "
                f"{cfg.axes[-1]!r}; a lid closes a vertical axis with walls "
                f"(boundaries.{vertical} = 'walls').")
        if abs(cfg.water_level - g.tank_size[-1]) > 1e-9 * g.tank_size[-1]:
            raise ConfigError(
                f"Key 'boundaries.lid' is true, but the water ends at {cfg.water_level:g} m, "
                f"below the lid at the tank top ({g.tank_size[-1]:g} m, geometry.tank_size); "
                "a closed channel is full: make geometry.water_origin + water_size reach the "
                "tank top.")
    for k, axis in enumerate(cfg.axes):
        key = "xyz"[k]
        if axis == "open" and k != 0:
            raise ConfigError(f"Key 'boundaries.{key}' has value 'open'; only x may be open.")
        if axis == "periodic":
            cells = g.tank_size[k] / dp
            if abs(cells - round(cells)) > 1e-6:
                raise ConfigError(
                    f"Key 'geometry.tank_size' has {g.tank_size[k]} m along the periodic axis "
                    f"{key}, which is not a whole number of particle spacings (fluid.dp = {dp}): "
                    f"use a multiple of dp, e.g. {round(cells) * dp:g}."
                )
            if g.tank_size[k] < 3 * 2.0 * cfg.smoothing_length:
                raise ConfigError(
                    f"Key 'geometry.tank_size' has {g.tank_size[k]} m along the periodic axis "
                    f"{key}; a period must be at least 3 kernel supports "
                    f"({6 * cfg.smoothing_length:g} m)."
                )
    if cfg.boundaries.x == "open" and cfg.inflow_speed <= 0.0:
        raise ConfigError(
            "boundaries.x = 'open' needs an inflow: set flow.velocity > 0 or flow.reynolds > 0."
        )
    if cfg.flow.reynolds > 0.0 and (cfg.reference_length <= 0.0 or cfg.fluid.nu <= 0.0):
        raise ConfigError(
            f"Key 'flow.reynolds' has value {cfg.flow.reynolds}; it needs a length (a body, or "
            f"flow.reference_length > 0) and fluid.nu > 0 (got {cfg.fluid.nu})."
        )
    if cfg.flow.body_force and len(cfg.flow.body_force) != cfg.dim:
        raise ConfigError(
            f"Key 'flow.body_force' has value {list(cfg.flow.body_force)}; it must have "
            f"{cfg.dim} entries, one per axis."
        )
    if len(cfg.metrics.analysis_window) not in (0, 2) or (
        len(cfg.metrics.analysis_window) == 2
        and not cfg.metrics.analysis_window[0] < cfg.metrics.analysis_window[1]
    ):
        raise ConfigError(
            f"Key 'metrics.analysis_window' has value {list(cfg.metrics.analysis_window)}; it "
            "must be empty (the last half of the run) or [t0, t1] with t0 < t1."
        )
    if len({b.slip for _, b in cfg.bodies}) > 1:
        raise ConfigError(
            "The bodies have different bodies.<name>.slip values "
            f"({', '.join(f'{n}: {b.slip}' for n, b in cfg.bodies)}); all bodies of a case must "
            "share one."
        )
    if cfg.bodies and cfg.dim == 3 and cfg.axes[-1] != "walls":
        raise ConfigError(
            f"Key 'boundaries.z' has value {cfg.axes[-1]!r}, but a 3D body stands on the bed "
            f"and runs up from the floor's wall layers: with [bodies] use boundaries.z = "
            f"'walls' (bodies: {', '.join(n for n, _ in cfg.bodies)}).")
    for name, body in cfg.bodies:
        if len(body.center) != 2:
            raise ConfigError(
                f"Key 'bodies.{name}.center' has value {list(body.center)}; it must be [x, y] "
                "(in 3D the position of the vertical axis)."
            )
        r = 0.5 * body.diameter
        for k in range(2):
            if not (r <= body.center[k] <= g.tank_size[k] - r) and cfg.axes[k] != "periodic":
                raise ConfigError(
                    f"Body '{name}' (bodies.{name}.center = {list(body.center)}, diameter "
                    f"{body.diameter}) does not fit inside the domain (geometry.tank_size = "
                    f"{list(g.tank_size)}) along axis {'xyz'[k]}."
                )
        if body.diameter < 2.0 * dp:
            raise ConfigError(
                f"Key 'bodies.{name}.diameter' has value {body.diameter}; it must be at least "
                f"2·fluid.dp = {2 * dp:g} m to be resolved at all."
            )
        if body.two_sided and cfg.walls.type != "adami":
            raise ConfigError(
                f"Key 'bodies.{name}.two_sided' is true, but walls.type = {cfg.walls.type!r}: "
                "a wall state per face needs the Adami walls (walls.type = 'adami').")
        if body.shape == "cylinder-bar":
            _check_cylinder_bar(cfg, name, body)
        elif body.bar_length > 0.0 or body.bar_thickness > 0.0:
            raise ConfigError(
                f"Keys 'bodies.{name}.bar_length' and 'bar_thickness' (values "
                f"{body.bar_length}, {body.bar_thickness}) describe the bar of shape "
                f"'cylinder-bar', but bodies.{name}.shape = {body.shape!r}: set shape = "
                "'cylinder-bar', or leave them out.")
        if body.motion != "none" and len(body.motion_amplitude) != 2:
            raise ConfigError(
                f"Key 'bodies.{name}.motion_amplitude' has value {list(body.motion_amplitude)}; "
                "it must be [Ax, Ay].")
        if body.motion != "none" and cfg.coupled and cfg.coupled_body[1] == name:
            raise ConfigError(
                f"Key 'bodies.{name}.motion' has value {body.motion!r}, but {name!r} is the "
                "coupled structure, whose motion the coupling sets: use motion = 'none'.")
        if body.strip_edges:
            _check_strips(cfg, name, body)
        if body.moment_point and len(body.moment_point) != cfg.dim:
            raise ConfigError(
                f"Key 'bodies.{name}.moment_point' has value {list(body.moment_point)}; it must "
                f"have {cfg.dim} entries or be empty."
            )


def _check_strips(cfg: CaseConfig, name: str, body: BodySection) -> None:
    """Strip edges: at least two, increasing, along an axis the case has."""
    edges = list(body.strip_edges)
    if len(edges) < 2 or any(hi <= lo for lo, hi in zip(edges, edges[1:], strict=False)):
        raise ConfigError(
            f"Key 'bodies.{name}.strip_edges' has value {edges}; it must hold at least two "
            "strictly increasing positions (m), the edges of one strip or more, or be empty.")
    if "xyz".index(body.strip_axis) >= cfg.dim:
        raise ConfigError(
            f"Key 'bodies.{name}.strip_axis' has value {body.strip_axis!r} in a {cfg.dim}D "
            f"case; it must be one of {list('xyz'[: cfg.dim])}.")


def _check_cylinder_bar(cfg: CaseConfig, name: str, body: BodySection) -> None:
    """A `cylinder-bar` body: 2D, a bar of positive length, thinner than the cylinder and
    thick enough for two particle rows, whose tip lies in the domain."""
    if cfg.dim != 2:
        raise ConfigError(
            f"Key 'bodies.{name}.shape' has value 'cylinder-bar' in a {cfg.dim}D case; that "
            "shape is available in 2D only: use shape = 'cylinder', or a 2D case.")
    if not body.bar_length > 0.0:
        raise ConfigError(
            f"Key 'bodies.{name}.bar_length' has value {body.bar_length}; shape "
            "'cylinder-bar' needs a bar: it must be greater than 0 m.")
    dp = cfg.fluid.dp
    if not 0.0 < body.bar_thickness < body.diameter:
        raise ConfigError(
            f"Key 'bodies.{name}.bar_thickness' has value {body.bar_thickness}; shape "
            f"'cylinder-bar' needs 0 < bar_thickness < diameter = {body.diameter} m.")
    if round(body.bar_thickness / dp) < 2:
        raise ConfigError(
            f"Key 'bodies.{name}.bar_thickness' has value {body.bar_thickness}; it must be at "
            f"least 1.5·fluid.dp = {1.5 * dp:g} m, so that the bar has two rows of particles "
            "(one row cannot carry both faces).")
    tip = body.center[0] + 0.5 * body.diameter + body.bar_length
    size = cfg.geometry.tank_size[0]
    if tip > size and cfg.axes[0] != "periodic":
        raise ConfigError(
            f"Key 'bodies.{name}.bar_length' has value {body.bar_length}; the bar's tip, at "
            f"x = {tip:g} m, lies outside the domain (geometry.tank_size = "
            f"{list(cfg.geometry.tank_size)}).")


def check_geometry(cfg: CaseConfig) -> None:
    """Reject impossible geometry: water outside the tank, dp too large, bad obstacles."""
    g = cfg.geometry
    dim = cfg.dim
    if dim not in (2, 3):
        raise ConfigError(
            f"Key 'geometry.tank_size' has value {list(g.tank_size)}; it must have 2 entries "
            "(2D: length, height) or 3 (3D: length, width, height)."
        )
    for key in ("water_origin", "water_size"):
        value = getattr(g, key)
        if len(value) != dim:
            raise ConfigError(
                f"Key 'geometry.{key}' has value {list(value)}; it must have {dim} entries, like "
                f"geometry.tank_size."
            )
    for k in range(dim):
        lo = g.water_origin[k]
        hi = lo + g.water_size[k]
        if lo < -1e-12 or hi > g.tank_size[k] + 1e-12:
            raise ConfigError(
                f"The water block (geometry.water_origin = {list(g.water_origin)}, "
                f"geometry.water_size = {list(g.water_size)}) lies outside the tank "
                f"(geometry.tank_size = {list(g.tank_size)}) along axis {k}: it must fit within "
                f"[0, {g.tank_size[k]}]."
            )
    dp = cfg.fluid.dp
    smallest = min(min(g.water_size), min(g.tank_size))
    if dp * 4 > smallest:
        raise ConfigError(
            f"Key 'fluid.dp' has value {dp}; it must be at most a quarter of the smallest tank "
            f"or water-block dimension ({smallest} m), so that at least 4 particles fit across "
            f"it: use fluid.dp ≤ {smallest / 4:g}."
        )
    for i, box in enumerate(g.obstacles):
        if len(box) != 2 * dim:
            raise ConfigError(
                f"Key 'geometry.obstacles[{i}]' has value {list(box)}; it must have {2 * dim} "
                f"entries (lower corner then upper corner)."
            )
        for k in range(dim):
            # An obstacle may stand above the tank's open top (DualSPHysics' CaseDambreak).
            top = g.tank_size[k] * (1.0 + (g.headroom if k == dim - 1 else 0.0))
            if not (0.0 <= box[k] < box[k + dim] <= top + 1e-12):
                raise ConfigError(
                    f"Key 'geometry.obstacles[{i}]' has value {list(box)}; along axis {k} it must "
                    f"satisfy 0 ≤ lower < upper ≤ {top:g} (inside the tank"
                    + (", or its headroom" if k == dim - 1 else "") + ")."
                )
    for i, probe in enumerate(cfg.output.probes):
        if len(probe) != dim or any(
            not (0.0 <= probe[k] <= g.tank_size[k]) for k in range(dim)
        ):
            raise ConfigError(
                f"Key 'output.probes[{i}]' has value {list(probe)}; a probe is a point with {dim} "
                f"coordinates inside the tank (geometry.tank_size = {list(g.tank_size)})."
            )
