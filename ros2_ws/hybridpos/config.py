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


@dataclass(frozen=True)
class Scanner:
    field_half_width_m: tuple[float, float, float] = _num(0.0, 0.5, "m")
    mode: str = _choice("ideal")


@dataclass(frozen=True)
class AxisDrive:
    """One axis of the rigid foundation plant: moving mass and a PD drive with feed-forward."""

    moving_mass_kg: float = _num(1.0, 1e5, "kg")
    position_stiffness_n_m: float = _num(0.0, 1e10, "N/m")
    velocity_damping_n_s_m: float = _num(0.0, 1e8, "N s/m")
    motor_constant_n_a: float = _num(1e-3, 1e4, "N/A")
    current_limit_a: float = _num(1e-3, 1e5, "A")


@dataclass(frozen=True)
class Plant:
    x: AxisDrive
    y: AxisDrive
    z: AxisDrive

    def axes(self) -> tuple[AxisDrive, AxisDrive, AxisDrive]:
        return (self.x, self.y, self.z)


@dataclass(frozen=True)
class Sensors:
    noise_enabled: bool
    seed: int = _num(0, 2**31 - 1)
    scale_resolution_m: float = _num(0.0, 1e-3, "m")
    scale_noise_std_m: float = _num(0.0, 1e-3, "m")
    accelerometer_noise_std_m_s2: float = _num(0.0, 10.0, "m/s^2")
    current_noise_std_a: float = _num(0.0, 100.0, "A")


@dataclass(frozen=True)
class MachineConfig:
    contract_version: int = _num(1, 1_000_000)
    timing: Timing = None  # type: ignore[assignment]
    travel: Travel = None  # type: ignore[assignment]
    path_limits: PathLimits = None  # type: ignore[assignment]
    scanner: Scanner = None  # type: ignore[assignment]
    plant: Plant = None  # type: ignore[assignment]
    sensors: Sensors = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        return _plain(dataclasses.asdict(self))

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False)

    def config_hash(self) -> str:
        """A short hash of the resolved configuration (models and caches are keyed by it)."""
        return hashlib.sha256(self.to_yaml().encode()).hexdigest()[:16]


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
            raise ConfigError(f"{source}: missing key '{key}'")
        values[name] = _value(hints[name], f, data[name], source, key)
    return cls(**values)


def _value(hint: Any, f: dataclasses.Field, raw: Any, source: str, key: str) -> Any:
    if dataclasses.is_dataclass(hint):
        return _build(hint, raw, source, key + ".")
    origin = typing.get_origin(hint)
    if origin is tuple:
        args = typing.get_args(hint)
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
