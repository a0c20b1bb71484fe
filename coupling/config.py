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

from coupling.schema import ConfigError, build_section, option, section_to_dict

CASE_TYPES = ("dam_break", "hydrostatic", "tank")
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
        "fraction of the tank height (the tank has no lid).",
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
    viscosity: str = option(
        "artificial", "Viscosity model: Monaghan artificial or Morris laminar.",
        choices=("artificial", "laminar"),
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
}
OPTIONAL_SECTIONS = ("structure",)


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
    structure: Any = None
    case_dir: Path | None = None
    sections_given: tuple[str, ...] = ()

    @property
    def has_fluid(self) -> bool:
        """A case with a fluid: it names [fluid] or [geometry], or has no [structure]."""
        given = set(self.sections_given)
        return bool(given & {"fluid", "geometry"}) or self.structure is None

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
        return self.fluid.c0_factor * math.sqrt(self.fluid.gravity * self.water_height)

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
        return out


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
    cfg = CaseConfig(**sections, structure=structure, case_dir=case_dir,
                     sections_given=tuple(sorted(table)))
    if not cfg.case.name and case_dir is not None:
        cfg = replace(cfg, case=replace(cfg.case, name=case_dir.resolve().name))
    if cfg.has_fluid:
        check_geometry(cfg)
    return cfg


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
