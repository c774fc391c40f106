"""Typed configuration: ros2_ws/config/*.yaml, one loader for the machine file and scenario overrides.

Every value is declared below with its unit in the name and its allowed range. The loader refuses unknown
keys, wrong types and out-of-range values, naming the file, the key, the value and the allowed range.
A scenario (DESIGN §7 `--scenario`) is a partial YAML with the same keys, merged over the machine file and
validated by the same code. Three keys are for scenarios (DESIGN §10; optional, absent = none): `plant_actual`
(the simulated machine where it differs from `plant`), `plant_drift` (linear ramps of plant values) and
`faults` (sensor and scanner faults). Only the machine and its head see them: `node_config` gives the
controller side `controller_view()`, and `config_hash()` (the model cache key) leaves them out.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from hybridpos import contract
from hybridpos.contract import CONTRACT_VERSION, NS_PER_S
from hybridpos.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent  # ros2_ws/
CONFIG_DIR = ROOT / "config"
PROGRAM_DIR = ROOT / "programs"
DEFAULT_CONFIG = CONFIG_DIR / "reference_machine.yaml"


def _num(lo: float, hi: float, unit: str = "") -> Any:
    return field(metadata={"range": (lo, hi), "unit": unit})


def _choice(*choices: str) -> Any:
    return field(metadata={"choices": choices})


@dataclass(frozen=True)
class Timing:
    control_period_s: float = _num(1e-4, 1e-2, "s")
    physics_period_s: float = _num(1e-6, 1e-2, "s")
    scanner_period_s: float = _num(1e-7, 1e-2, "s")
    lockstep_timeout_s: float = _num(0.1, 600.0, "s")
    startup_timeout_s: float = _num(1.0, 600.0, "s")
    settle_time_s: float = _num(0.0, 10.0, "s")
    clock_every_cycles: int = _num(1, 10)
    mode: str = _choice("lockstep", "realtime")

    @property
    def control_period_ns(self) -> int:
        return round(self.control_period_s * NS_PER_S)

    @property
    def physics_steps_per_cycle(self) -> int:
        return round(self.control_period_s / self.physics_period_s)

    @property
    def scanner_steps_per_cycle(self) -> int:
        return round(self.control_period_s / self.scanner_period_s)


@dataclass(frozen=True)
class Travel:
    x_m: tuple[float, float] = _num(-10.0, 10.0, "m")
    y_m: tuple[float, float] = _num(-10.0, 10.0, "m")
    z_m: tuple[float, float] = _num(-2.0, 2.0, "m")

    def bounds(self) -> tuple[tuple[float, float], ...]:
        return (self.x_m, self.y_m, self.z_m)


@dataclass(frozen=True)
class PathLimits:
    """Limits of the hybrid system's TCP path (not of one axis), used by the trajectory planner."""

    max_feed_m_s: float = _num(1e-3, 10.0, "m/s")
    cutting_acceleration_m_s2: float = _num(0.1, 1000.0, "m/s^2")
    cutting_jerk_m_s3: float = _num(1.0, 1e6, "m/s^3")
    rapid_velocity_m_s: float = _num(1e-3, 10.0, "m/s")
    rapid_acceleration_m_s2: float = _num(0.1, 1000.0, "m/s^2")
    rapid_jerk_m_s3: float = _num(1.0, 1e6, "m/s^3")
    centripetal_acceleration_m_s2: float = _num(0.1, 1e4, "m/s^2")  # v²/r on arcs; above it F is reduced


@dataclass(frozen=True)
class ScannerConfig:
    """The galvo scanner head (DESIGN §4, §6): deflection x, y and focus shift z within ±field_half_width_m.

    `ideal` (the paper): massless and infinitely fast, the deflection is the command. `dynamic`: per axis
    ẍ + 2ζω ẋ + ω² x = ω² u(t − τ), ω = 2π natural_frequency_hz, ζ = damping_ratio, τ = delay_s, u the command
    clamped to the field (scanner_node.scanner); its constant-velocity lag (tracking error) is τ + 2ζ/ω.
    """

    field_half_width_m: tuple[float, float, float] = _num(0.0, 0.5, "m")
    mode: str = _choice("ideal", "dynamic")
    natural_frequency_hz: tuple[float, float, float] = _num(1.0, 1e5, "Hz")
    damping_ratio: tuple[float, float, float] = _num(0.05, 5.0)
    delay_s: float = _num(0.0, 0.01, "s")

    def tracking_error_s(self) -> tuple[float, float, float]:
        """The dynamic scanner's lag at constant velocity per axis, τ + 2ζ/ω (SCANLAB's "tracking error")."""
        return tuple(self.delay_s + 2.0 * z / (2.0 * math.pi * f)  # type: ignore[return-value]
                     for f, z in zip(self.natural_frequency_hz, self.damping_ratio))


@dataclass(frozen=True)
class Guide:
    """One guide compliance: a spring-damper normal to the guiding direction (the paper's c_gy, c_yx, ...)."""

    stiffness_n_m: float = _num(1e4, 1e11, "N/m")
    damping_n_s_m: float = _num(0.0, 1e7, "N s/m")


@dataclass(frozen=True)
class Guides:
    """Guide compliances: first letter the body (g gantry, y Y slide, z Z slide), second the direction."""

    gantry_y: Guide
    gantry_z: Guide
    y_slide_x: Guide
    y_slide_z: Guide
    z_slide_x: Guide
    z_slide_y: Guide


@dataclass(frozen=True)
class BendingMode:
    """A first bending mode of the bridge at the centre (FE): c0 = m0 (2π f0)², damping constant."""

    frequency_hz: float = _num(0.5, 1000.0, "Hz")
    modal_mass_kg: float = _num(0.1, 1e5, "kg")
    damping_n_s_m: float = _num(0.0, 1e7, "N s/m")

    @property
    def stiffness_n_m(self) -> float:
        return self.modal_mass_kg * (2.0 * math.pi * self.frequency_hz) ** 2


@dataclass(frozen=True)
class Bridge:
    """The bridge (gantry) on the X guides, with its first horizontal (x) and vertical (z) bending modes.

    Q(a) = 16 (a/L)² (1 − a/L)², clamped to [q_min, 1], a = y + L/2 the Y slide's position from a support;
    c(a) = c0/Q(a), m(a) = m0/Q(a). Bodies: main m1 = m_B − m_x(a), x-mode body m_x(a) − m_z(a), z-mode
    body m_z(a) (the Y slide's base), so the x mode carries m_x(a) and the z mode m_z(a) and Σ = m_B.
    """

    mass_kg: float = _num(1.0, 1e5, "kg")
    span_m: float = _num(0.1, 50.0, "m")
    q_min: float = _num(0.01, 1.0)
    horizontal: BendingMode = None  # type: ignore[assignment]
    vertical: BendingMode = None  # type: ignore[assignment]

    def q(self, y_m: float) -> float:
        """Q(a) at Y slide position y (a = y + L/2), clamped to [q_min, 1]."""
        u = min(max(y_m / self.span_m + 0.5, 0.0), 1.0)
        return min(max(16.0 * u * u * (1.0 - u) ** 2, self.q_min), 1.0)


@dataclass(frozen=True)
class Slide:
    """A rigid slide (the Y slide: carriage, Z guides and Z motor)."""

    mass_kg: float = _num(0.1, 1e5, "kg")


@dataclass(frozen=True)
class ZSlide:
    """The Z slide (ram) with the scanner head at its lower end and the focal point below it.

    Verification model: 3 equal rigid bodies (length/3 each) joined by rotational springs about x and y.
    """

    mass_kg: float = _num(0.1, 1e5, "kg")
    length_m: float = _num(0.05, 5.0, "m")
    width_m: float = _num(0.01, 2.0, "m")
    focal_distance_m: float = _num(0.0, 2.0, "m")
    joint_stiffness_n_m_rad: float = _num(1e3, 1e12, "N m/rad")
    joint_damping_n_m_s_rad: float = _num(0.0, 1e8, "N m s/rad")

    def segment_inertia_kg_m2(self) -> float:
        """Inertia of one third about its centre (axis normal to the ram): m/3 ((l/3)² + w²)/12."""
        m, length, w = self.mass_kg / 3.0, self.length_m / 3.0, self.width_m
        return m * (length * length + w * w) / 12.0


@dataclass(frozen=True)
class Friction:
    """Stribeck guide friction, the paper's Eq. (4).

    F = sign(v) (F_k + (F_S − F_k) e^(−(|v|/v_St)^δ) + σ|v|)
    """

    static_n: float = _num(0.0, 1e5, "N")
    kinetic_n: float = _num(0.0, 1e5, "N")
    stribeck_velocity_m_s: float = _num(1e-4, 10.0, "m/s")
    form_factor: float = _num(0.1, 10.0)
    viscous_n_s_m: float = _num(0.0, 1e6, "N s/m")


@dataclass(frozen=True)
class AxisDrive:
    """Cascade drive of one axis: position P, velocity PI, current loop (first order), K_M, current limit.

    i_ref = clip((K_vp (k_vff v* + K_v (p* − p) − v) + I + k_aff m a*) / K_M, ±I_max), İ = K_vp/T_n (…),
    di/dt = 2π f_i (i_ref − i), F = K_M i; m is the axis' rigid moving mass.
    """

    position_gain_1_s: float = _num(0.0, 1e4, "1/s")
    velocity_gain_n_s_m: float = _num(0.0, 1e8, "N s/m")
    integral_time_s: float = _num(1e-4, 100.0, "s")
    current_bandwidth_hz: float = _num(10.0, 1e5, "Hz")
    motor_constant_n_a: float = _num(1e-3, 1e4, "N/A")
    current_limit_a: float = _num(1e-3, 1e5, "A")
    velocity_feedforward: float = _num(0.0, 1.0)
    acceleration_feedforward: float = _num(0.0, 1.0)


@dataclass(frozen=True)
class Drives:
    x: AxisDrive
    y: AxisDrive
    z: AxisDrive

    def axes(self) -> tuple[AxisDrive, AxisDrive, AxisDrive]:
        return (self.x, self.y, self.z)


@dataclass(frozen=True)
class AxisFriction:
    x: Friction
    y: Friction
    z: Friction

    def axes(self) -> tuple[Friction, Friction, Friction]:
        return (self.x, self.y, self.z)


@dataclass(frozen=True)
class PlantConfig:
    """The reference machine (DESIGN §6): compliant gantry, Y-dependent bridge modes, cascade drives."""

    structure: str = _choice("flexible", "rigid")
    z_slide_model: str = _choice("condensed", "three_body")
    max_mode_step: float = _num(0.05, 2.0, "rad")
    bridge: Bridge = None  # type: ignore[assignment]
    y_slide: Slide = None  # type: ignore[assignment]
    z_slide: ZSlide = None  # type: ignore[assignment]
    guides: Guides = None  # type: ignore[assignment]
    drives: Drives = None  # type: ignore[assignment]
    friction: AxisFriction = None  # type: ignore[assignment]

    def axis_masses_kg(self) -> tuple[float, float, float]:
        """Rigid moving mass of each axis (the drives' feed-forward mass): X all, Y both slides, Z the ram."""
        ms = self.y_slide.mass_kg + self.z_slide.mass_kg
        return (self.bridge.mass_kg + ms, ms, self.z_slide.mass_kg)

    def stiffness_bounds(self, q: float) -> list[tuple[str, float]]:
        """(what, ω bound in rad/s) for every body and drive loop at bending factor Q = q.

        Gershgorin on M⁻¹K in absolute coordinates: each mode's ω² <= max over bodies of 2 Σ k / m (springs
        at the body along one axis), with the drives free (locking them cannot raise the highest mode). The
        Z slide's thirds add 2·2 c_φ / I per hinge pair; a drive's velocity loop adds K_vp / m (explicit).
        """
        b, g, zs = self.bridge, self.guides, self.z_slide
        my, mz = self.y_slide.mass_kg, zs.mass_kg
        mxq, mzq = b.horizontal.modal_mass_kg / q, b.vertical.modal_mass_kg / q
        cxq, czq = b.horizontal.stiffness_n_m / q, b.vertical.stiffness_n_m / q
        m1 = b.mass_kg - mxq
        gy, gz = g.gantry_y.stiffness_n_m, g.gantry_z.stiffness_n_m
        yx, yz = g.y_slide_x.stiffness_n_m, g.y_slide_z.stiffness_n_m
        zx, zy = g.z_slide_x.stiffness_n_m, g.z_slide_y.stiffness_n_m
        out: list[tuple[str, float]] = []
        if self.structure == "flexible":
            nodes = [("bridge main body along x (bridge.horizontal)", cxq, m1),
                     ("bridge x-mode body (bridge.horizontal, guides.y_slide_x)", cxq + yx, mxq),
                     ("Y slide along x (guides.y_slide_x, guides.z_slide_x)", yx + zx, my),
                     ("Z slide along x (guides.z_slide_x)", zx, mz),
                     ("bridge along y (guides.gantry_y)", gy, b.mass_kg),
                     ("Y slide along y (guides.z_slide_y)", zy, my),
                     ("Z slide along y (guides.z_slide_y)", zy, mz),
                     ("bridge along z (guides.gantry_z, bridge.vertical)", gz + czq, b.mass_kg - mzq),
                     ("bridge z-mode body (bridge.vertical, guides.y_slide_z)", czq + yz, mzq),
                     ("Y slide along z (guides.y_slide_z)", yz, my)]
            out += [(name, math.sqrt(2.0 * k / m)) for name, k, m in nodes]
            if self.z_slide_model == "three_body":
                out.append(("Z slide thirds (z_slide.joint_stiffness_n_m_rad)",
                            math.sqrt(4.0 * zs.joint_stiffness_n_m_rad / zs.segment_inertia_kg_m2())))
        drive_masses = (m1, my, mz) if self.structure == "flexible" else self.axis_masses_kg()
        for name, d, m in zip("xyz", self.drives.axes(), drive_masses):
            out.append((f"drives.{name}.velocity_gain_n_s_m", d.velocity_gain_n_s_m / m))
        return out


@dataclass(frozen=True)
class Sensors:
    """Linear scales, accelerometer at the scanner head, drive current (seeded noise, switchable)."""

    noise_enabled: bool
    seed: int = _num(0, 2**31 - 1)
    scale_resolution_m: float = _num(0.0, 1e-3, "m")
    scale_noise_std_m: float = _num(0.0, 1e-3, "m")
    accelerometer_noise_density_m_s2_rthz: float = _num(0.0, 1.0, "m/s^2/sqrt(Hz)")
    accelerometer_bandwidth_hz: float = _num(1.0, 1e5, "Hz")
    accelerometer_bias_m_s2: tuple[float, float, float] = _num(-10.0, 10.0, "m/s^2")
    current_noise_std_a: float = _num(0.0, 100.0, "A")
    current_resolution_a: float = _num(0.0, 10.0, "A")


FAULT_SIGNALS = ("linear_scale", "accelerometer", "drive_current", "scanner")
FAULT_KINDS = ("nan", "stuck", "bias", "drift", "spike", "gain", "delay")
VALUED_FAULT_KINDS = ("bias", "drift", "spike", "gain", "delay")  # the kinds that need a `value`
SCENARIO_KEYS = ("plant_actual", "plant_drift", "faults")
MACHINE_NODES = (contract.SIM, contract.SCANNER)  # the nodes that are the machine: they see SCENARIO_KEYS


@dataclass(frozen=True)
class PlantDrift:
    """A linear ramp of one plant value (DESIGN §10): `key` (dotted below plant:) moves from its actual value
    at `from_s` to `to` at `to_s`."""

    key: str
    to: float
    from_s: float = _num(0.0, math.inf, "s")
    to_s: float = _num(0.0, math.inf, "s")


@dataclass(frozen=True, kw_only=True)
class Fault:
    """An injected fault (DESIGN §10) of one sensor signal (or the scanner) of one axis, from `start_s` for
    `duration_s` (None: to the end). `value` (SI) is None for nan and stuck; a delay is a whole number of
    control periods."""

    signal: str = _choice(*FAULT_SIGNALS)
    axis: str = _choice(*contract.AXES)
    kind: str = _choice(*FAULT_KINDS)
    value: float | None = None
    start_s: float = _num(0.0, math.inf, "s")
    duration_s: float | None = None


@dataclass(frozen=True)
class Kerf:
    """The tool table of kerf (cutter radius) compensation: G41/G42 D n offsets the path by half of
    kerf_width_m[n − 1] (D0 or no D: no offset); G41.1/G42.1 D give the width in the program instead."""

    kerf_width_m: tuple[float, ...] = field(default=(), metadata={"range": (0.0, 0.05), "unit": "m"})


@dataclass(frozen=True)
class MachineConfig:
    contract_version: int = _num(1, 1_000_000)
    timing: Timing = None  # type: ignore[assignment]
    travel: Travel = None  # type: ignore[assignment]
    path_limits: PathLimits = None  # type: ignore[assignment]
    scanner: ScannerConfig = None  # type: ignore[assignment]
    plant: PlantConfig = None  # type: ignore[assignment]
    sensors: Sensors = None  # type: ignore[assignment]
    kerf: Kerf = field(default_factory=Kerf, metadata={"optional": True})  # absent in older configs and bags
    plant_actual: PlantConfig | None = None  # the simulated machine, where it differs from `plant`
    plant_drift: tuple[PlantDrift, ...] = ()
    faults: tuple[Fault, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """Plain data; the scenario keys only where set, `plant_actual` as the values that differ from `plant`."""
        out = _plain(dataclasses.asdict(self))
        if self.plant_actual is not None:
            out["plant_actual"] = _difference(out["plant_actual"], out["plant"])
        out["faults"] = [{k: v for k, v in f.items() if v is not None} for f in out["faults"]]
        return {k: v for k, v in out.items() if k not in SCENARIO_KEYS or v}

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False)

    def _hash(self, *left_out: str) -> str:
        kept = {k: v for k, v in self.to_dict().items() if k not in left_out}
        return hashlib.sha256(yaml.safe_dump(kept, sort_keys=False).encode()).hexdigest()[:16]

    def config_hash(self) -> str:
        """A short hash of the nominal configuration without its `scanner` and `kerf` sections (models and caches
        are keyed by it): neither acts on the plant or the sensors, so the identified models serve every scanner
        mode and field and every kerf table. The scenario keys are left out too: the controller never sees them."""
        return self._hash("scanner", "kerf", *SCENARIO_KEYS)

    def identification_hash(self) -> str:
        """The key of models identified on this configuration's simulated machine: `config_hash()` of the
        nominal machine, a hash of nominal + variation (and faults) when the scenario keys are set."""
        return self._hash("scanner", "kerf")

    def controller_view(self) -> MachineConfig:
        """What the controller side (trajectory_node, compensator_node) is given: the nominal machine."""
        return dataclasses.replace(self, plant_actual=None, plant_drift=(), faults=())

    def actual_plant(self) -> PlantConfig:
        """The simulated machine at t = 0: `plant` with `plant_actual` merged."""
        return self.plant if self.plant_actual is None else self.plant_actual

    def plant_drift_value(self, key: str, t_s: float) -> float:
        """Plant value `key` (dotted below plant:) at time t under `plant_drift`: the actual value, moved
        linearly to each ramp's `to` over [from_s, to_s] (the ramps of one key do not overlap)."""
        value = float(_leaf(self.actual_plant(), key))
        for ramp in sorted((d for d in self.plant_drift if d.key == key), key=lambda d: d.from_s):
            if t_s <= ramp.from_s:
                break
            u = min((t_s - ramp.from_s) / (ramp.to_s - ramp.from_s), 1.0)
            value += (ramp.to - value) * u
        return value

    def plant_at(self, t_s: float) -> PlantConfig:
        """The simulated machine at time t: `actual_plant()` with every drifting key at its value at t."""
        plant = self.actual_plant()
        for key in dict.fromkeys(d.key for d in self.plant_drift):
            plant = _with_leaf(plant, key, self.plant_drift_value(key, t_s))
        return plant


def node_config(config: MachineConfig, node: str) -> MachineConfig:
    """The configuration `node` is given (DESIGN §10): the machine (sim_node) and its head (scanner_node) get
    all of it, the controller side (trajectory_node, compensator_node) `controller_view()`."""
    return config if node in MACHINE_NODES else config.controller_view()


def _difference(actual: dict[str, Any], nominal: dict[str, Any]) -> dict[str, Any]:
    """The entries of `actual` whose values differ from `nominal`, nested."""
    out = {}
    for key, value in actual.items():
        if isinstance(value, dict):
            sub = _difference(value, nominal[key])
            if sub:
                out[key] = sub
        elif value != nominal[key]:
            out[key] = value
    return out


def _leaf(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def _with_leaf(obj: Any, dotted: str, value: Any) -> Any:
    head, _, rest = dotted.partition(".")
    return dataclasses.replace(obj, **{head: _with_leaf(getattr(obj, head), rest, value) if rest else value})


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


# --- loading ------------------------------------------------------------------------------------


def load_config(path: str | Path = DEFAULT_CONFIG, *, overrides: dict[str, Any] | None = None,
                overrides_source: str = "overrides") -> MachineConfig:
    """Load and validate a machine configuration; `overrides` (a scenario) is merged over it first."""
    path = Path(path)
    data = read_yaml_mapping(path)
    source = str(path)
    if overrides:
        known = {**data, "plant_actual": data.get("plant", {}), "plant_drift": [], "faults": []}
        _check_override_keys(overrides, known, overrides_source, "")
        data = _merge(data, overrides)
        source = f"{path} + {overrides_source}"
    return config_from_dict(data, source)


def load_scenario(path: str | Path, base: str | Path = DEFAULT_CONFIG) -> MachineConfig:
    """The machine file with the scenario file's overrides merged over it."""
    return load_config(base, overrides=read_yaml_mapping(Path(path)), overrides_source=str(path))


class _YamlLoader(yaml.SafeLoader):
    """SafeLoader that also reads exponent floats without a sign or dot (`2.1e7`, `1e-4`) as numbers."""


_YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?$|^[-+]?\.(?:inf|Inf|INF)$"
               r"|^\.(?:nan|NaN|NAN)$"),
    list("-+0123456789."),
)


def parse_yaml(text: str) -> Any:
    return yaml.load(text, Loader=_YamlLoader)


def read_yaml_mapping(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read configuration ({exc.strerror})") from None
    try:
        data = parse_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of configuration keys at top level")
    return data


def config_from_dict(data: dict[str, Any], source: str = "<config>") -> MachineConfig:
    config = _build(MachineConfig, data, source, "", optional=SCENARIO_KEYS)
    _check_consistency(config, source)
    return _with_scenario(config, data, source)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            out[key] = _merge(base[key], value)
        else:
            out[key] = value
    return out


def _check_override_keys(over: dict[str, Any], base: dict[str, Any], source: str, prefix: str) -> None:
    for key, value in over.items():
        if key not in base:
            raise ConfigError(f"{source}: unknown key '{prefix}{key}' (allowed: {', '.join(base)})")
        if isinstance(value, dict) and isinstance(base[key], dict):
            _check_override_keys(value, base[key], source, f"{prefix}{key}.")


def _build(cls: type, data: Any, source: str, prefix: str, optional: tuple[str, ...] = ()) -> Any:
    """An instance of `cls` from `data`; the `optional` fields are allowed in `data` and left at their default."""
    where = prefix.rstrip(".") or "top level"
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: '{where}' must be a mapping, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            raise ConfigError(f"{source}: unknown key '{prefix}{key}' (allowed: {', '.join(fields)})")
    values = {}
    for name, f in fields.items():
        key = prefix + name
        if name in optional:
            continue
        if name not in data:
            if f.metadata.get("optional"):
                continue
            raise ConfigError(f"{source}: missing key '{key}'")
        values[name] = _value(hints[name], f, data[name], source, key)
    return cls(**values)


def _value(hint: Any, f: dataclasses.Field, raw: Any, source: str, key: str) -> Any:
    if dataclasses.is_dataclass(hint):
        return _build(hint, raw, source, key + ".")
    origin = typing.get_origin(hint)
    if origin is tuple:
        args = typing.get_args(hint)
        if args[1:] == (Ellipsis,):  # a list of any length
            if not isinstance(raw, (list, tuple)):
                raise ConfigError(f"{source}: '{key}' must be a list of numbers, got {raw!r}")
            return tuple(_scalar(args[0], f, v, source, f"{key}[{i}]") for i, v in enumerate(raw))
        if not isinstance(raw, (list, tuple)) or len(raw) != len(args):
            raise ConfigError(f"{source}: '{key}' must be a list of {len(args)} numbers, got {raw!r}")
        return tuple(_scalar(a, f, v, source, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, raw)))
    if isinstance(hint, types.UnionType):
        raise TypeError(f"unsupported config type for {key}")
    return _scalar(hint, f, raw, source, key)


def _scalar(hint: Any, f: dataclasses.Field, raw: Any, source: str, key: str) -> Any:
    if hint is bool:
        if not isinstance(raw, bool):
            raise ConfigError(f"{source}: '{key}' must be true or false, got {raw!r}")
        return raw
    if hint is str:
        choices = f.metadata.get("choices", ())
        if not isinstance(raw, str) or (choices and raw not in choices):
            raise ConfigError(f"{source}: '{key}' = {raw!r} is not one of {', '.join(choices)}")
        return raw
    if hint is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ConfigError(f"{source}: '{key}' must be an integer, got {raw!r}")
        value: float = raw
    else:
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise ConfigError(f"{source}: '{key}' must be a number, got {raw!r}")
        value = float(raw)
        if not math.isfinite(value):
            raise ConfigError(f"{source}: '{key}' = {raw!r} is not a finite number")
    lo, hi = f.metadata.get("range", (-math.inf, math.inf))
    if not lo <= value <= hi:
        unit = f.metadata.get("unit", "")
        raise ConfigError(f"{source}: '{key}' = {raw!r} is out of range [{lo:g}, {hi:g}]{' ' + unit if unit else ''}")
    return value


def _divides(fine_s: float, coarse_s: float) -> bool:
    fine_ns, coarse_ns = fine_s * NS_PER_S, coarse_s * NS_PER_S
    if abs(fine_ns - round(fine_ns)) > 1e-6 * max(1.0, fine_ns):
        return abs(coarse_s / fine_s - round(coarse_s / fine_s)) < 1e-9
    return round(coarse_ns) % round(fine_ns) == 0 if round(fine_ns) > 0 else False


def _check_consistency(config: MachineConfig, source: str) -> None:
    if config.contract_version != CONTRACT_VERSION:
        raise ConfigError(f"{source}: contract_version {config.contract_version} does not match this "
                          f"software's contract version {CONTRACT_VERSION}")
    t = config.timing
    if abs(t.control_period_s * NS_PER_S - t.control_period_ns) > 1e-6:
        raise ConfigError(f"{source}: 'timing.control_period_s' = {t.control_period_s} is not a whole "
                          "number of nanoseconds")
    for name in ("physics_period_s", "scanner_period_s"):
        fine = getattr(t, name)
        if fine > t.control_period_s or not _divides(fine, t.control_period_s):
            raise ConfigError(f"{source}: 'timing.{name}' = {fine} must divide 'timing.control_period_s' = "
                              f"{t.control_period_s} exactly")
    for axis, (lo, hi) in zip("xyz", config.travel.bounds()):
        if not lo < 0.0 < hi:
            raise ConfigError(f"{source}: 'travel.{axis}_m' = [{lo}, {hi}] must contain the origin (0) "
                              "with lower < upper")
    half_span = config.plant.bridge.span_m / 2.0
    if not -half_span < config.travel.y_m[0] and config.travel.y_m[1] < half_span:
        raise ConfigError(f"{source}: 'travel.y_m' = {list(config.travel.y_m)} must lie inside the bridge "
                          f"span (-{half_span:g}, {half_span:g}) m of 'plant.bridge.span_m'")
    _check_plant(config.plant, t.physics_period_s, source)


def _check_plant(plant: PlantConfig, physics_period_s: float, source: str, key: str = "plant") -> None:
    """Masses positive at every Y position and a physics period short enough for the stiffest element;
    `key` is where `plant` comes from (plant, plant_actual) in messages."""
    b = plant.bridge
    mx, mz = b.horizontal.modal_mass_kg, b.vertical.modal_mass_kg
    if plant.structure == "flexible":
        if not mz < mx:
            raise ConfigError(f"{source}: '{key}.bridge.vertical.modal_mass_kg' = {mz:g} must be below "
                              f"'{key}.bridge.horizontal.modal_mass_kg' = {mx:g} "
                              "(x-mode body m_x(a) − m_z(a) > 0)")
        if not mx / b.q_min < b.mass_kg:
            raise ConfigError(f"{source}: '{key}.bridge.q_min' = {b.q_min:g} makes the bridge main body "
                              f"m_B − m_x/Q = {b.mass_kg - mx / b.q_min:g} kg <= 0 near the supports; "
                              f"allowed: q_min > m_x/m_B = {mx / b.mass_kg:.4g} "
                              f"(or a larger '{key}.bridge.mass_kg')")
    for axis, fr in zip("xyz", plant.friction.axes()):
        if fr.kinetic_n > fr.static_n:
            raise ConfigError(f"{source}: '{key}.friction.{axis}.kinetic_n' = {fr.kinetic_n:g} must not "
                              f"exceed 'static_n' = {fr.static_n:g}")
    limit = plant.max_mode_step
    for q in (b.q_min, 1.0):
        for name, omega in plant.stiffness_bounds(q):
            if omega * physics_period_s > limit:
                raise ConfigError(
                    f"{source}: 'timing.physics_period_s' = {physics_period_s:g} is too long for the {name} "
                    f"(ω ≈ {omega:.4g} rad/s, {omega / (2 * math.pi):.4g} Hz at Q = {q:g}); allowed: "
                    f"physics_period_s <= {limit / omega:.3g} s "
                    f"({key}.max_mode_step = {limit:g} rad per step)")


# --- scenario keys (DESIGN §10) -----------------------------------------------------------------


def _with_scenario(config: MachineConfig, data: dict[str, Any], source: str) -> MachineConfig:
    """`config` with the scenario keys of `data` validated: plant_actual like plant (merged over it, cross-field
    checks included), every plant_drift ramp on a numeric plant key within its range, every fault complete."""
    period_s = config.timing.physics_period_s
    actual = None
    if data.get("plant_actual"):
        if not isinstance(data["plant_actual"], dict):
            raise ConfigError(f"{source}: 'plant_actual' must be a mapping of plant keys, got {data['plant_actual']!r}")
        merged = _merge(data["plant"], data["plant_actual"])
        actual = _build(PlantConfig, merged, source, "plant_actual.")
        _check_plant(actual, period_s, source, "plant_actual")
    drifts = tuple(_drift(raw, source, f"plant_drift[{i}]") for i, raw in enumerate(_list(data, "plant_drift", source)))
    faults = tuple(_fault(raw, config.timing.control_period_s, source, f"faults[{i}]")
                   for i, raw in enumerate(_list(data, "faults", source)))
    config = dataclasses.replace(config, plant_actual=None if actual == config.plant else actual,
                                 plant_drift=drifts, faults=faults)
    for i, d in enumerate(drifts):
        for e in drifts[:i]:
            if e.key == d.key and e.from_s < d.to_s and d.from_s < e.to_s:
                raise ConfigError(f"{source}: 'plant_drift[{i}]' ramps '{d.key}' over [{d.from_s:g}, {d.to_s:g}] s, "
                                  f"overlapping an earlier ramp over [{e.from_s:g}, {e.to_s:g}] s")
    for t_s in sorted({t for d in drifts for t in (d.from_s, d.to_s)}):
        try:
            _check_plant(config.plant_at(t_s), period_s, source, "plant")
        except ConfigError as exc:
            raise ConfigError(f"{source}: under 'plant_drift' at t = {t_s:g} s: {str(exc)[len(source) + 2:]}") from None
    return config


def _list(data: dict[str, Any], key: str, source: str) -> list[Any]:
    raw = data.get(key) or []
    if not isinstance(raw, list):
        raise ConfigError(f"{source}: '{key}' must be a list, got {raw!r}")
    return raw


def _entry(cls: type, raw: Any, source: str, where: str, optional: tuple[str, ...] = ()) -> dict[str, Any]:
    """The keys of one list entry, checked against the fields of `cls` (all required but `optional`)."""
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: '{where}' must be a mapping, got {raw!r}")
    names = [f.name for f in dataclasses.fields(cls)]
    for key in raw:
        if key not in names:
            raise ConfigError(f"{source}: unknown key '{where}.{key}' (allowed: {', '.join(names)})")
    for name in names:
        if name not in raw and name not in optional:
            raise ConfigError(f"{source}: missing key '{where}.{name}'")
    return raw


def _plant_leaf(key: Any) -> tuple[Any, dataclasses.Field] | None:
    """(type, field) of the numeric leaf `key` (dotted below plant:), None if there is none."""
    cls: Any = PlantConfig
    parts = key.split(".") if isinstance(key, str) else [None]
    for i, part in enumerate(parts):
        fields = {f.name: f for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else {}
        if part not in fields:
            return None
        cls = typing.get_type_hints(cls)[part]
        if i == len(parts) - 1:
            return (cls, fields[part]) if cls is float else None
    return None


def _drift(raw: Any, source: str, where: str) -> PlantDrift:
    entry = _entry(PlantDrift, raw, source, where)
    leaf = _plant_leaf(entry["key"])
    if leaf is None:
        raise ConfigError(f"{source}: '{where}.key' = {entry['key']!r} is not a numeric key below plant: "
                          "(e.g. bridge.horizontal.frequency_hz)")
    hint, f = leaf
    to = _scalar(hint, f, entry["to"], source, f"{where}.to")
    spans = {name: _scalar(float, _field(PlantDrift, name), entry[name], source, f"{where}.{name}")
             for name in ("from_s", "to_s")}
    if not spans["from_s"] < spans["to_s"]:
        raise ConfigError(f"{source}: '{where}.from_s' = {entry['from_s']!r} must be below "
                          f"'{where}.to_s' = {entry['to_s']!r}")
    return PlantDrift(entry["key"], to, **spans)


MAX_FAULT_DELAY_S = 1.0


def _fault(raw: Any, control_period_s: float, source: str, where: str) -> Fault:
    entry = _entry(Fault, raw, source, where, optional=("value", "duration_s"))
    text = {name: _scalar(str, _field(Fault, name), entry[name], source, f"{where}.{name}")
            for name in ("signal", "axis", "kind")}
    signal, kind = text["signal"], text["kind"]
    if signal == "scanner" and kind != "stuck":
        raise ConfigError(f"{source}: '{where}.kind' = {kind!r}: a scanner fault is 'stuck' (the galvo stays "
                          "where it is); the other kinds are for linear_scale, accelerometer, drive_current")
    value = None
    if kind in VALUED_FAULT_KINDS:
        if "value" not in entry:
            raise ConfigError(f"{source}: missing key '{where}.value' (a {kind} fault needs one, SI units)")
        limits = field(metadata={"range": (0.0, MAX_FAULT_DELAY_S), "unit": "s"}) if kind == "delay" else field()
        value = _scalar(float, limits, entry["value"], source, f"{where}.value")
        periods = value / control_period_s
        if kind == "delay" and abs(periods - round(periods)) > 1e-9 * max(1.0, periods):
            raise ConfigError(f"{source}: '{where}.value' = {entry['value']!r} must be a whole number of control "
                              f"periods ({control_period_s:g} s): a sensor reports once per cycle")
    elif "value" in entry:
        raise ConfigError(f"{source}: '{where}.value' = {entry['value']!r}: a {kind} fault takes no value")
    duration = None
    if "duration_s" in entry:
        if kind == "spike":
            raise ConfigError(f"{source}: '{where}.duration_s': a spike is one sample (at start_s), it has no "
                              "duration")
        duration = _scalar(float, field(metadata={"range": (0.0, math.inf), "unit": "s"}), entry["duration_s"],
                           source, f"{where}.duration_s")
        if not duration > 0.0:
            raise ConfigError(f"{source}: '{where}.duration_s' = {entry['duration_s']!r} must be > 0 s "
                              "(leave it out for a fault to the end)")
    start = _scalar(float, _field(Fault, "start_s"), entry["start_s"], source, f"{where}.start_s")
    return Fault(signal=signal, axis=text["axis"], kind=kind, value=value, start_s=start, duration_s=duration)


def _field(cls: type, name: str) -> dataclasses.Field:
    return next(f for f in dataclasses.fields(cls) if f.name == name)
