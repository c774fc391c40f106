"""The strategy interface (DESIGN §5) and its one validated settings model (ROS-free).

A strategy is called once per cycle k with the trajectory setpoint for [t_k, t_k+1] and the sensor frame
stamped t_k, and returns the axis command and the scanner command for [t_k, t_k+1], both two-point PVA.

`StrategySettings` holds every strategy parameter with its bounds (`SettingSpec`, one place): the node's
parameter descriptors, the CLI, the sweep spec and the batch engine all construct it, so a value is accepted
or refused everywhere with the same message. Bounds that depend on the machine (the cut-off below the Nyquist
limit of the control rate) are checked by `check_for_period`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Protocol

import numpy as np

from compensator_node.fault_monitor import FaultEvent
from hybridpos.errors import BadInputError
from hybridpos.pva import PvaSegment


class SettingsError(BadInputError):
    """A strategy setting is of the wrong type or out of its range; the message names it and the range."""


@dataclass(frozen=True, slots=True)
class SensorFrame:
    """The sensor topics stamped t_k (DESIGN §4), per axis x, y, z."""

    stamp_ns: int
    scale_position_m: np.ndarray
    scale_velocity_m_s: np.ndarray
    specific_force_m_s2: np.ndarray
    drive_current_a: np.ndarray


@dataclass(frozen=True)
class SettingSpec:
    """Description and bounds of one setting: closed range [lo, hi] (numbers) or choices (strings).

    `live`: the compensator node applies a change at run time (at the next cycle boundary); the others are
    read-only once the node runs."""

    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
    live: bool = False
    unit: str = ""


def _setting(default: Any, spec: SettingSpec) -> Any:
    return field(default=default, metadata={"spec": spec})


MIN_CUTOFF_HZ = 0.01


@dataclass(frozen=True)
class StrategySettings:
    """The compensator's parameters; the same names as the node's ROS parameters."""

    strategy: str = _setting("none", SettingSpec("compensation strategy"))
    filter_order: int = _setting(1, SettingSpec("frequency_split low-pass order", 1, 2, live=True))
    cutoff_frequency_hz: float = _setting(3.0, SettingSpec(
        "frequency_split low-pass cut-off (below the Nyquist limit 0.5 / control_period_s)", MIN_CUTOFF_HZ,
        live=True, unit="Hz"))
    model_dir: str = _setting("", SettingSpec("Kalman model directory; empty = the cache of this plant configuration"))
    max_hold_cycles: int = _setting(5, SettingSpec(
        "Kalman: cycles a non-finite sensor value is bridged by the prediction", 0, 1000, live=True))
    scanner_precompensation: bool = _setting(False, SettingSpec(
        "scanner command through the inverse of the dynamic scanner model (needs scanner.mode dynamic)", live=True))
    schedule_mode: str = _setting("blend", SettingSpec(
        "scheduled Kalman: blend the models on the measured y, or switch to the nearest", choices=("blend", "switch")))
    timing_file: str = _setting("", SettingSpec(
        "scheduled Kalman: sensor timing identified now (YAML); empty = as when the models were made"))
    schedule_y_m: tuple[float, ...] = _setting((), SettingSpec(
        "scheduled Kalman: grid of model positions; empty = the default grid", -10.0, 10.0, unit="m"))
    adaptive_range_percent: float = _setting(8.0, SettingSpec(
        "adaptive Kalman: the bank's models span the identified mode frequency ± this", 0.1, 30.0, unit="%"))
    adaptive_step_percent: float = _setting(1.0, SettingSpec(
        "adaptive Kalman: frequency step between the bank's models (<= adaptive_range_percent)", 0.1, 30.0,
        unit="%"))
    adaptive_memory_s: float = _setting(0.0, SettingSpec(
        "adaptive Kalman: forgetting time of the cost that picks the models; 0 = measured default (acc 0.04 s, "
        "current 0.3 s)", 0.0, 10.0, unit="s"))
    # the Kalman process noise per cycle (kalman_strategy.KalmanTuning: what was measured with these defaults)
    kalman_acc_input_std_m_s2: float = _setting(5e-4, SettingSpec(
        "kalman_acc*: model error as noise on the commanded acceleration, per cycle", 1e-7, 1.0, live=True,
        unit="m/s²"))
    kalman_acc_force_step_std_m: float = _setting(2e-7, SettingSpec(
        "kalman_acc*: increments of the quasi-static force displacement per cycle", 1e-12, 1e-3, live=True,
        unit="m"))
    kalman_acc_bias_step_std_m_s2: float = _setting(1e-4, SettingSpec(
        "kalman_acc*: increments of the accelerometer bias per cycle", 1e-8, 1.0, live=True, unit="m/s²"))
    kalman_current_input_std_m_s2: float = _setting(2e-4, SettingSpec(
        "kalman_current*: model error as noise on the commanded acceleration, per cycle", 1e-7, 1.0, live=True,
        unit="m/s²"))
    kalman_current_force_step_std_m: float = _setting(5e-7, SettingSpec(
        "kalman_current*: increments of the quasi-static force displacement per cycle", 1e-12, 1e-3, live=True,
        unit="m"))
    kalman_current_bias_step_std_a: float = _setting(0.005, SettingSpec(
        "kalman_current*: increments of the drive-current bias per cycle", 1e-6, 10.0, live=True, unit="A"))

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, check_setting(f.name, getattr(self, f.name)))

    def check_for_period(self, control_period_s: float) -> StrategySettings:
        """Refuse a cut-off at or above the Nyquist limit of the control rate; returns self."""
        nyquist_hz = 0.5 / control_period_s
        if not self.cutoff_frequency_hz < nyquist_hz:
            raise SettingsError(f"'cutoff_frequency_hz' = {self.cutoff_frequency_hz:g} is out of range "
                                f"[{MIN_CUTOFF_HZ:g}, {nyquist_hz:g}) Hz (below the Nyquist limit 0.5 / "
                                f"control_period_s)")
        return self


SETTING_SPECS: dict[str, SettingSpec] = {f.name: f.metadata["spec"] for f in fields(StrategySettings)}
LIVE_SETTINGS: tuple[str, ...] = tuple(name for name, spec in SETTING_SPECS.items() if spec.live)
PARAMETERS_STATUS = "parameters"  # the /diagnostics status of a live change: "compensator_node: parameters"
PARAMETERS_MESSAGE = "live parameters applied from this cycle on"
DEFAULTS: dict[str, Any] = {f.name: f.default for f in fields(StrategySettings)}


def check_setting(name: str, value: Any) -> Any:
    """The value of setting `name` converted to its type (an integer is a valid float), or SettingsError."""
    if name not in SETTING_SPECS:
        raise SettingsError(f"unknown strategy setting '{name}' (known: {', '.join(SETTING_SPECS)})")
    spec, default = SETTING_SPECS[name], DEFAULTS[name]
    if isinstance(default, tuple):
        if not isinstance(value, (tuple, list)):
            raise SettingsError(f"'{name}' must be a list of numbers, got {value!r}")
        return tuple(_number(f"{name}[{i}]", v, spec, float) for i, v in enumerate(value))
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise SettingsError(f"'{name}' must be true or false, got {value!r}")
        return value
    if isinstance(default, str):
        if not isinstance(value, str) or (spec.choices and value not in spec.choices):
            allowed = f"one of {', '.join(spec.choices)}" if spec.choices else "a string"
            raise SettingsError(f"'{name}' = {value!r} is not {allowed}")
        return value
    return _number(name, value, spec, type(default))


def _number(name: str, value: Any, spec: SettingSpec, kind: type) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (kind is int and not isinstance(value, int)):
        raise SettingsError(f"'{name}' must be {'an integer' if kind is int else 'a number'}, got {value!r}")
    if not math.isfinite(value):
        raise SettingsError(f"'{name}' = {value!r} is not a finite number")
    lo = -math.inf if spec.lo is None else spec.lo
    hi = math.inf if spec.hi is None else spec.hi
    if not lo <= value <= hi:
        unit = f" {spec.unit}" if spec.unit else ""
        upper = "" if spec.hi is None else f"{spec.hi:g}"
        raise SettingsError(f"'{name}' = {value!r} is out of range [{lo:g}, {upper or '∞'}]{unit}")
    return kind(value)


def setting_text(value: bool | int | float | str) -> str:
    """A scalar setting as text (bag metadata, parameter statuses): `setting_from_text` reads it back exactly."""
    return str(value).lower() if isinstance(value, bool) else repr(value) if isinstance(value, float) else str(value)


def setting_from_text(name: str, text: str) -> Any:
    """The value of scalar setting `name` written by `setting_text`."""
    kind = type(DEFAULTS[name])
    return text.lower() == "true" if kind is bool else kind(text)


def live_values(settings: StrategySettings) -> dict[str, str]:
    """Every live setting as text: the values of a PARAMETERS_STATUS."""
    return {name: setting_text(getattr(settings, name)) for name in LIVE_SETTINGS}


def node_parameters(settings: StrategySettings) -> dict[str, bool | int | float | str]:
    """The scalar settings as compensator_node's ROS parameters (floats as floats); empty strings left out."""
    out: dict[str, bool | int | float | str] = {}
    for f in fields(settings):
        value = getattr(settings, f.name)
        if isinstance(value, (bool, int, float, str)) and value != "":
            out[f.name] = float(value) if isinstance(DEFAULTS[f.name], float) else value
    return out


def settings_metadata(settings: StrategySettings) -> dict[str, str]:
    """The scalar settings (the node's ROS parameters) as bag metadata strings; empty strings left out.
    Replay restores them from these."""
    return {name: setting_text(value) for name, value in node_parameters(settings).items()}


class Strategy(Protocol):
    name: str

    @property
    def status(self) -> str:
        """"ok", or a warning for /diagnostics (e.g. a sensor value bridged by the prediction)."""
        ...

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        """(axis command, scanner command) for [t_k, t_k+1]."""
        ...

    def take_events(self) -> list[FaultEvent]:
        """The sensor faults detected since the last call (compensator_node.fault_monitor; none without sensors)."""
        ...

    def health(self) -> dict[str, float]:
        """Model health per measurement (empty for a strategy without a model)."""
        ...

    def retune(self, settings: StrategySettings) -> None:
        """Apply the LIVE_SETTINGS of `settings` that concern this strategy from the next `step` on, its state
        going on (a run's settings change at a cycle boundary: compensator_node.registry.retune)."""
        ...


class PathOnly:
    """A strategy that reads no sensor: nothing to detect, no model to be healthy (and no live setting but
    what it overrides)."""

    status = "ok"

    def take_events(self) -> list[FaultEvent]:
        return []

    def health(self) -> dict[str, float]:
        return {}

    def retune(self, settings: StrategySettings) -> None:
        """No live setting concerns the path alone."""
