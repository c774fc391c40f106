"""`kalman_acc_scheduled`, `kalman_current_scheduled` (DESIGN §5): the Kalman estimation of kalman_strategy
with models identified at several Y positions y_1 < … < y_n, scheduled on the measured Y (the linear scale).

Why: the coupled bridge mode moves with y (f(a) ≈ (1/2π)·√(c0 / (m0 + Q(a)·m_slides)), DESIGN §6), so a model
identified at the centre is wrong off-centre, and model error dominates the residual.

Form (a bank of local estimators with blended outputs, compensator_node.kalman_bank): every grid model i has its
own steady-state Kalman estimator (kalman_strategy's, same disturbance model and tuning), and all of them run every
cycle on the same measurements and inputs, so each one is always converged on the present data. The output is

    ê = Σ_i w_i(y) ê_i,      w_i(y) = linear-interpolation (hat) weights on the grid, clamped at its ends,

with y the scale reading of the Y axis at t_k. The weights are continuous in y, so the output is continuous
(bumpless) while the schedule moves; `mode="switch"` uses the nearest grid model instead (w = one-hot), which is
bumpless in the estimator states (all run) but steps the output at the midpoints. Black-box models from separate
identifications have unrelated state coordinates, so the matrices themselves are not interpolated.

Sensor timing (compensator_node.sensor_timing): the models hold the sensor timing they were identified with; when the
machine's sensor was re-identified with another lag (`timing_file`), the second measurement is shifted by the
difference before it reaches the estimators.

Start: every estimator starts settled (kalman_strategy.AxisFilter.start): model state at rest under the input
before the first stamp, disturbances explaining the first measurement.

Choice, measured (batch engine, noise on, max contour error µm; `bench_scheduled.schedule_design_rows`, grid
models from `identify --schedule`):
    case (y)                      fixed   3-pt blend  5-pt blend  5-pt switch  model made at y
    mousehole 21 m/min (−0.8)     405.6     16.3        16.3        16.3          16.3
    mousehole 21 m/min (−0.6)     283.3     72.7        15.4       148.4          11.6
    r18 corner 50 m/min (−0.8)   1284.9     56.1        46.0        85.7          85.7   (y runs to −0.7)
    r18 corner 50 m/min (+0.8)   1356.4     41.6        41.6        41.6          41.6   (y runs to +0.9)
Blending on the 5-point grid −0.8, −0.4, 0, 0.4, 0.8 m (SCHEDULE_Y_M) is the default: switching steps the output
when y crosses a midpoint (148 µm at −0.6), 3 points interpolate too coarsely (73 µm), and along a path that
moves in y the blend beats any single model (46 vs 86 µm on the corner). An LPV model (interpolating the
matrices) needs a common state basis; the separately identified black-box models have none (orders 6–12
differ between positions), so it was not built, and nothing here shows it would be better.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from compensator_node.fault_monitor import MonitorSettings
from compensator_node.kalman_bank import BankAxisFilter
from compensator_node.kalman_strategy import (
    DEFAULT_TUNING,
    MONITOR_SETTINGS,
    AxisFilter,
    KalmanEstimation,
    KalmanTuning,
)
from compensator_node.model_store import load_schedule, model_dir_for, schedule_timing_path
from compensator_node.sensor_timing import LagCorrector, load_timings
from compensator_node.statespace import StateSpaceModel
from compensator_node.strategy import SensorFrame, StrategySettings
from hybridpos.config import MachineConfig
from hybridpos.contract import AXES
from hybridpos.pva import PvaSegment

SCHEDULE_MODES = ("blend", "switch")


def schedule_weights(y_m: float, grid_m: Sequence[float], mode: str = "blend") -> np.ndarray:
    """Weights of the grid models at y: hat functions (sum 1, clamped outside the grid) or nearest one-hot."""
    grid = np.asarray(grid_m, dtype=float)
    w = np.zeros(len(grid))
    if mode == "switch":
        w[int(np.argmin(np.abs(grid - y_m)))] = 1.0
        return w
    if mode != "blend":
        raise ValueError(f"schedule mode {mode!r} is not one of {SCHEDULE_MODES}")
    y = float(np.clip(y_m, grid[0], grid[-1]))
    j = int(np.clip(np.searchsorted(grid, y, side="right") - 1, 0, len(grid) - 2)) if len(grid) > 1 else 0
    if len(grid) == 1:
        w[0] = 1.0
        return w
    s = (y - grid[j]) / (grid[j + 1] - grid[j])
    w[j], w[j + 1] = 1.0 - s, s
    return w


class KalmanScheduled(KalmanEstimation):
    """Shared body of the scheduled strategies; `bank` maps grid y (m) → {axis index → model}."""

    def __init__(self, config: MachineConfig, bank: dict[float, dict[int, StateSpaceModel]],
                 max_hold_cycles: int = 5, tuning: KalmanTuning = DEFAULT_TUNING, mode: str = "blend",
                 lag_correction_s: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
                 monitor: MonitorSettings = MONITOR_SETTINGS) -> None:
        if mode not in SCHEDULE_MODES:
            raise ValueError(f"schedule mode {mode!r} is not one of {SCHEDULE_MODES}")
        self.grid_m = tuple(sorted(bank))
        centre = bank[min(self.grid_m, key=abs)]
        super().__init__(config, centre, max_hold_cycles, tuning, monitor)
        self.mode = mode
        self._banks = {a: BankAxisFilter([AxisFilter(bank[y][a], self.signal, config, tuning)
                                                for y in self.grid_m]) for a in self._axes}
        self._filters = self._banks  # type: ignore[assignment]  # KalmanEstimation.step drives the banks
        self._lag = LagCorrector(np.asarray(lag_correction_s, dtype=float), config.timing.control_period_s)
        self.schedule_y_m = 0.0

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        y = float(sensors.scale_position_m[1])
        if np.isfinite(y):
            self.schedule_y_m = y
            w = schedule_weights(y, self.grid_m, self.mode)
            for f in self._banks.values():
                f.estimator.weights = w
        if self._lag.active and self.signal == "acc":
            sensors = dataclasses.replace(sensors, specific_force_m_s2=self._lag.step(sensors.specific_force_m_s2))
        elif self._lag.active:
            sensors = dataclasses.replace(sensors, drive_current_a=self._lag.step(sensors.drive_current_a))
        return super().step(setpoint, sensors)


class KalmanAccScheduled(KalmanScheduled):
    name, signal = "kalman_acc_scheduled", "acc"


class KalmanCurrentScheduled(KalmanScheduled):
    name, signal = "kalman_current_scheduled", "current"


def lag_correction_s(config: MachineConfig, signal: str, model_dir: Path | None, timing_file: Path) -> np.ndarray:
    """Δ per axis = lag now (`timing_file`) − lag the models were identified with (the model directory's file);
    0 for an axis the timing file leaves out."""
    directory = model_dir_for(config, model_dir)
    made, now = load_timings(schedule_timing_path(directory, signal), signal), load_timings(timing_file, signal)
    return np.array([now[a].lag_s - made[a].lag_s if a in now else 0.0 for a in AXES])


def make_scheduled(settings: StrategySettings, config: MachineConfig, cls: type[KalmanScheduled]) -> KalmanScheduled:
    """The scheduled strategy `cls` under `settings` (models from settings.model_dir or the cache)."""
    model_dir = Path(settings.model_dir) if settings.model_dir else None
    lag = (lag_correction_s(config, cls.signal, model_dir, Path(settings.timing_file)) if settings.timing_file
           else np.zeros(3))
    grid = settings.schedule_y_m or None
    return cls(config, load_schedule(config, cls.signal, model_dir, grid), max_hold_cycles=settings.max_hold_cycles,
               tuning=KalmanTuning.of(settings), mode=settings.schedule_mode, lag_correction_s=lag)
