"""Speed of the compensator's per-axis estimator step (`hybridpos bench compensator`).

The estimator is the two-mass drive (compensator_node.synthetic) augmented with the force and bias states
(6 states, 2 measurements, 1 input), in the fast steady-state form and in filterpy's full form; and the
whole `kalman_acc`, `kalman_acc_adaptive` and `input_shaper_ei` strategy steps (3 axes, the same model standing
in for the identified ones, scanner PVA included). Each figure is the best of 5 repeats of the mean time per call.
Required (a bound row, hybridpos.bench.bounds): the per-axis filter step <= 20 µs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from compensator_node.adaptive import KalmanAccAdaptive
from compensator_node.input_shaper import make_input_shaper
from compensator_node.kalman import FullEstimator, NoiseModel, SteadyStateEstimator, augment
from compensator_node.kalman_strategy import KalmanAcc
from compensator_node.statespace import StateSpaceModel
from compensator_node.strategy import SensorFrame, Strategy
from compensator_node.synthetic import two_mass_drive
from hybridpos.bench.bounds import judge
from hybridpos.config import MachineConfig, load_config
from hybridpos.pva import Pva, PvaSegment


def _best_mean_us(call: Callable[[], object], calls: int, repeats: int = 5) -> float:
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            call()
        best = min(best, (time.perf_counter() - start) / calls)
    return best * 1e6


def bench_compensator(calls: int = 20000) -> dict[str, Any]:
    """µs per call: steady-state step, its hold step, and filterpy's update + predict (same system)."""
    plant = two_mass_drive()
    noise = NoiseModel((1e-8, 1e-2), 1e-6, 1.0, 1e-4)
    system = augment(plant.model, ("lin", "acc"), "tcp", plant.disturbance_b, noise, plant.disturbance_d, "acc")
    fast, full = SteadyStateEstimator(system), FullEstimator(system)
    y, u = np.array([1e-6, 0.01]), np.array([1e-4])
    step_us = _best_mean_us(lambda: fast.step(y, u), calls)
    return {
        "state_dim": float(system.dim),
        "steady_state_step_us": step_us,
        "steady_state_hold_us": _best_mean_us(lambda: fast.hold(u), calls),
        "filterpy_step_us": _best_mean_us(lambda: full.step(y, u), max(1, calls // 10)),
        "kalman_acc_strategy_3_axes_us": _strategy_step_us(plant.model, KalmanAcc, max(1, calls // 4)),
        "kalman_acc_adaptive_strategy_3_axes_us": _strategy_step_us(plant.model, KalmanAccAdaptive,
                                                                    max(1, calls // 10)),
        "input_shaper_ei_3_axes_us": _strategy_step_us(plant.model, make_shaper, max(1, calls // 4)),
        "required": [judge("per-axis estimator step (steady state)", step_us, upper=20.0, unit="µs", digits=2)],
    }


def make_shaper(config: MachineConfig, models: dict[int, StateSpaceModel]) -> Strategy:
    return make_input_shaper("ei", models, config.timing.control_period_s)


def _strategy_step_us(base: StateSpaceModel, build: Callable[[MachineConfig, dict[int, StateSpaceModel]], Strategy],
                      calls: int) -> float:
    """One strategy step on three axes, the same model standing in for the identified ones. The adaptive bank
    is at its largest: the two-mass model has a structural mode (≈ 45 Hz) on every axis, 9 members each
    (± 8 % in 2 % steps; on the reference machine only x and z have one)."""
    config = load_config()
    meta = {"output_means": [0.0, 0.0, 0.0], "input_mean": [0.0, 0.0]}
    model = StateSpaceModel(base.A, np.hstack([base.B, base.B]), base.C, np.zeros((3, 2)),
                            config.timing.control_period_s, ("a_cmd", "v_cmd"), ("lin", "acc", "err"), meta)
    strategy = build(config, {axis: model for axis in range(3)})
    rest = Pva.rest(np.zeros(3))
    setpoint = PvaSegment(0, config.timing.control_period_s, rest, rest)
    frame = SensorFrame(0, np.zeros(3), np.zeros(3), np.array([0.0, 0.0, 9.81]), np.zeros(3))
    return _best_mean_us(lambda: strategy.step(setpoint, frame), calls)
