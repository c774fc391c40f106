"""Compensation strategies (DESIGN §5): one small interface, one class each (ROS-free).

A strategy is called once per cycle k with the trajectory setpoint for [t_k, t_k+1] and the sensor frame
stamped t_k, and returns the axis command and the scanner command for [t_k, t_k+1], both two-point PVA.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Protocol

import numpy as np

from compensator_node.lowpass import LowPass
from hybridpos.config import MachineConfig
from hybridpos.errors import BadInputError
from hybridpos.pva import PvaSegment


@dataclass(frozen=True, slots=True)
class SensorFrame:
    """The sensor topics stamped t_k (DESIGN §4), per axis x, y, z."""

    stamp_ns: int
    scale_position_m: np.ndarray
    scale_velocity_m_s: np.ndarray
    specific_force_m_s2: np.ndarray
    drive_current_a: np.ndarray


@dataclass(frozen=True)
class StrategySettings:
    """The compensator's parameters; the same names as the node's ROS parameters."""

    strategy: str = "none"
    filter_order: int = 1
    cutoff_frequency_hz: float = 3.0
    model_dir: str = ""  # Kalman models; "" = the cache of this plant configuration
    max_hold_cycles: int = 5  # Kalman: cycles a non-finite sensor value may be bridged by the prediction
    scanner_precompensation: bool = False  # scanner command through the inverse dynamic scanner model
    schedule_mode: str = "blend"  # scheduled Kalman: "blend" (interpolate on y) or "switch" (nearest model)
    timing_file: str = ""  # scheduled Kalman: the sensor timing identified now; "" = as the models were made
    schedule_y_m: tuple[float, ...] = ()  # scheduled Kalman: grid of model positions; () = the default grid


def settings_metadata(settings: StrategySettings) -> dict[str, str]:
    """The scalar settings (the node's ROS parameters) as bag metadata strings; empty strings left out.
    Replay restores them from these."""
    out = {}
    for f in fields(settings):
        value = getattr(settings, f.name)
        if isinstance(value, (bool, int, float, str)) and value != "":
            out[f.name] = str(value).lower() if isinstance(value, bool) else repr(value) if isinstance(
                value, float) else str(value)
    return out


class Strategy(Protocol):
    name: str
    status: str  # "ok", or a warning for /diagnostics (e.g. a sensor value bridged by the prediction)

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        """(axis command, scanner command) for [t_k, t_k+1]."""
        ...


class NoCompensation:
    """`none`: the axes get the path, the scanner stays at zero."""

    name = "none"
    status = "ok"

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        return setpoint, PvaSegment.hold(setpoint.t0_ns, setpoint.duration_s, np.zeros(3))


class FrequencySplit:
    """`frequency_split`: causal per-axis low-pass of the path to the axes, path − filtered to the scanner.

    The filter integrates the path's quintic Hermite exactly over each period (compensator_node.lowpass), so axis command + scanner command = path at both ends of every period.
    """

    name = "frequency_split"
    status = "ok"

    def __init__(self, settings: StrategySettings, start_position_m: np.ndarray) -> None:
        self._filter = LowPass(settings.filter_order, settings.cutoff_frequency_hz, start_position_m)

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        axes = self._filter.step(setpoint)
        return axes, setpoint - axes


STRATEGIES = ("none", "frequency_split", "kalman_acc", "kalman_current", "kalman_acc_scheduled",
              "kalman_current_scheduled")


def make_strategy(settings: StrategySettings, config: MachineConfig,
                  start_position_m: np.ndarray | None = None) -> Strategy:
    """The strategy named in `settings`, wrapped in the scanner pre-compensation when that is on."""
    strategy = _base_strategy(settings, config, start_position_m)
    if settings.scanner_precompensation:
        from compensator_node.precompensation import Precompensated, ScannerInverse

        return Precompensated(strategy, ScannerInverse(config.scanner))
    return strategy


def _base_strategy(settings: StrategySettings, config: MachineConfig, start_position_m: np.ndarray | None) -> Strategy:
    """The strategy named in `settings`; refuses unknown names with the list of known ones."""
    start = np.zeros(3) if start_position_m is None else np.asarray(start_position_m, dtype=float)
    if settings.strategy == "none":
        return NoCompensation()
    if settings.strategy == "frequency_split":
        return FrequencySplit(settings, start)
    if settings.strategy in ("kalman_acc", "kalman_current"):
        from compensator_node.kalman_strategy import KalmanAcc, KalmanCurrent, load_axis_models

        cls = KalmanAcc if settings.strategy == "kalman_acc" else KalmanCurrent
        models = load_axis_models(config, cls.signal, Path(settings.model_dir) if settings.model_dir else None)
        return cls(config, models, max_hold_cycles=settings.max_hold_cycles)
    if settings.strategy in ("kalman_acc_scheduled", "kalman_current_scheduled"):
        from compensator_node.scheduled import make_scheduled

        return make_scheduled(settings, config)
    raise BadInputError(f"unknown strategy '{settings.strategy}' (known: {', '.join(STRATEGIES)})")
