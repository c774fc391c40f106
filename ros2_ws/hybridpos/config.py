"""Typed configuration: ros2_ws/config/*.yaml, one loader for the machine file and scenario overrides.

Every value is declared below with its unit in the name and its allowed range. The loader refuses unknown
keys, wrong types and out-of-range values, naming the file, the key, the value and the allowed range.
A scenario (DESIGN §7 `--scenario`) is a partial YAML with the same keys, merged over the machine file and
validated by the same code.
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
class Scanner:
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
        m, l, w = self.mass_kg / 3.0, self.length_m / 3.0, self.width_m
        return m * (l * l + w * w) / 12.0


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
class Plant:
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
    scanner: Scanner = None  # type: ignore[assignment]
    plant: Plant = None  # type: ignore[assignment]
    sensors: Sensors = None  # type: ignore[assignment]
    kerf: Kerf = field(default_factory=Kerf, metadata={"optional": True})  # absent in configs before issue 17

    def to_dict(self) -> dict[str, Any]:
        return _plain(dataclasses.asdict(self))

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False)

    def config_hash(self) -> str:
        """A short hash of the resolved configuration without its `scanner` and `kerf` sections (models and
        caches are keyed by it): neither acts on the plant or the sensors, so the identified models serve every
        scanner mode and field and every kerf table."""
        plant_side = {k: v for k, v in self.to_dict().items() if k not in ("scanner", "kerf")}
        return hashlib.sha256(yaml.safe_dump(plant_side, sort_keys=False).encode()).hexdigest()[:16]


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
        _check_override_keys(overrides, data, overrides_source, "")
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
    config = _build(MachineConfig, data, source, "")
    _check_consistency(config, source)
    return config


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


def _build(cls: type, data: Any, source: str, prefix: str) -> Any:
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


def _check_plant(plant: Plant, physics_period_s: float, source: str) -> None:
    """Masses positive at every Y position and a physics period short enough for the stiffest element."""
    b = plant.bridge
    mx, mz = b.horizontal.modal_mass_kg, b.vertical.modal_mass_kg
    if plant.structure == "flexible":
        if not mz < mx:
            raise ConfigError(f"{source}: 'plant.bridge.vertical.modal_mass_kg' = {mz:g} must be below "
                              f"'plant.bridge.horizontal.modal_mass_kg' = {mx:g} "
                              "(x-mode body m_x(a) − m_z(a) > 0)")
        if not mx / b.q_min < b.mass_kg:
            raise ConfigError(f"{source}: 'plant.bridge.q_min' = {b.q_min:g} makes the bridge main body "
                              f"m_B − m_x/Q = {b.mass_kg - mx / b.q_min:g} kg <= 0 near the supports; "
                              f"allowed: q_min > m_x/m_B = {mx / b.mass_kg:.4g} "
                              "(or a larger 'plant.bridge.mass_kg')")
    for axis, fr in zip("xyz", plant.friction.axes()):
        if fr.kinetic_n > fr.static_n:
            raise ConfigError(f"{source}: 'plant.friction.{axis}.kinetic_n' = {fr.kinetic_n:g} must not "
                              f"exceed 'static_n' = {fr.static_n:g}")
    limit = plant.max_mode_step
    for q in (b.q_min, 1.0):
        for name, omega in plant.stiffness_bounds(q):
            if omega * physics_period_s > limit:
                raise ConfigError(
                    f"{source}: 'timing.physics_period_s' = {physics_period_s:g} is too long for the {name} "
                    f"(ω ≈ {omega:.4g} rad/s, {omega / (2 * math.pi):.4g} Hz at Q = {q:g}); allowed: "
                    f"physics_period_s <= {limit / omega:.3g} s "
                    f"(plant.max_mode_step = {limit:g} rad per step)")
