"""Batch-engine runs of study cases on a process pool (the paper and robustness studies share them).

Every case is one run of hybridpos.engine.run scored by hybridpos.scoring; friction measurements (Table 1) run
on the plant (sim_node.friction_measure). Workers are forked (they start in ms; each builds its own MuJoCo model).
The robustness study runs groups of cases on one machine each (`run_groups`), sharing one plant run among the
strategies that give the axes the path (hybridpos.study.shared_plant) and building each strategy once per worker.
"""

from __future__ import annotations

import copy
import dataclasses
import multiprocessing
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from compensator_node.registry import make_strategy
from compensator_node.strategy import Strategy, StrategySettings
from hybridpos import contract, engine
from hybridpos.config import MachineConfig, node_config
from hybridpos.contract import NS_PER_S
from hybridpos.pva import Pva, PvaSegment
from hybridpos.recording import FineSeries, Recording
from hybridpos.scoring import score_recording
from hybridpos.study.cases import M_MIN, Case, CaseResult, FrictionPoint, case_program
from hybridpos.study.shared_plant import CommandDiffers, PlaybackPlant, RecordingPlant
from sim_node.friction_measure import breakaway_ramp, drive_force_at_constant_speed_n
from sim_node.plant import Plant


def run_case(case: Case, config: MachineConfig, *, plant: engine.PlantLike | None = None,
             strategy: Strategy | None = None, samples: bool = True, path_deviation: bool = False) -> CaseResult:
    """One case on the batch engine, scored (DESIGN §9); keeps the fine samples of the cutting window unless
    `samples` is off, and with `path_deviation` the axis command's (`command_contour_max_m`). `plant` and
    `strategy` as hybridpos.engine.run takes them."""
    started = time.perf_counter()
    rec = engine.run(case_program(case, config), case.settings(), config, plant=plant, strategy=strategy).recording
    score = score_recording(rec)
    t_ns = rec.tcp_actual.times_ns
    sel = (t_ns >= score.window_start_s * NS_PER_S) & (t_ns <= score.window_end_s * NS_PER_S)
    if not samples:
        sel[:] = False
    use = score.scanner.use_pct[:2]
    deviation = command_contour_max_m(rec) if path_deviation else None
    return CaseResult(case, score.contour.max_m, score.contour.rms_m, score.contour_true.max_m,
                      score.scanner.saturation_time_s, max(u or 0.0 for u in use), time.perf_counter() - started,
                      t_ns[sel] / NS_PER_S, rec.tcp_true.points_m[sel], rec.tcp_actual.points_m[sel], deviation)


def command_contour_max_m(recording: Recording) -> float:
    """The axis command's largest XY distance from the programmed geometry over the cut (DESIGN §9 window),
    sampled at the fine times: what a path-shaping strategy costs before any vibration."""
    times = recording.tcp_actual.times_ns
    mc, period = recording.machine_command, recording.control_period_ns
    k = np.clip((times - 1) // period, 0, len(mc.stamps_ns) - 1)  # (t_k−1, t_k] lies in command k−1
    points = np.empty((len(times), 3))
    for j in np.unique(k):
        seg = PvaSegment(int(mc.stamps_ns[j]), period / NS_PER_S, Pva(mc.p0[j], mc.v0[j], mc.a0[j]),
                         Pva(mc.p1[j], mc.v1[j], mc.a1[j]))
        sel = k == j
        points[sel] = seg.positions((times[sel] - mc.stamps_ns[j]) / NS_PER_S)
    shaped = dataclasses.replace(recording, tcp_actual=FineSeries(times, points))
    return score_recording(shaped).contour.max_m


_PROTOTYPES: dict[tuple[StrategySettings, str], Strategy] = {}


def _strategy(case: Case, config: MachineConfig) -> Strategy:
    """A fresh copy of the case's strategy for the controller's view of `config`, built once per process."""
    controller = node_config(config, contract.COMPENSATOR)
    key = (case.settings(), controller.to_yaml())
    if key not in _PROTOTYPES:
        _PROTOTYPES[key] = make_strategy(case.settings(), controller)
    return copy.deepcopy(_PROTOTYPES[key])


def run_on_one_plant(cases: Sequence[Case], config: MachineConfig) -> list[CaseResult]:
    """Cases of one program on one machine: the first runs a live plant that is recorded, the others replay it
    while their axis commands are the recorded ones (hybridpos.study.shared_plant), else run live. Scores and
    the command's path deviation, no fine samples."""
    recorded: RecordingPlant | None = None
    out = []
    for case in cases:
        if recorded is not None:
            try:
                out.append(run_case(case, config, plant=PlaybackPlant(recorded), strategy=_strategy(case, config),
                                    samples=False, path_deviation=True))
                continue
            except CommandDiffers:
                pass
        plant = RecordingPlant(Plant(config))
        out.append(run_case(case, config, plant=plant, strategy=_strategy(case, config), samples=False,
                            path_deviation=True))
        recorded = recorded or plant
    return out


def run_groups(groups: Sequence[tuple[Sequence[Case], MachineConfig]], *, jobs: int = 2,
               progress: Callable[[int], object] | None = None) -> list[CaseResult]:
    """`run_on_one_plant` for every group in `jobs` worker processes; `progress(n)` after each group."""
    context = multiprocessing.get_context("fork")
    results: list[CaseResult] = []
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        futures = [pool.submit(run_on_one_plant, cases, config) for cases, config in groups]
        for future in as_completed(futures):
            value = future.result()
            results += value
            if progress is not None:
                progress(len(value))
    return results


def measure_friction(speed_m_min: float) -> FrictionPoint:
    """Table 1 row on the plant: the breakaway force at 0 m/min, else the drive force at constant speed."""
    started = time.perf_counter()
    force = (breakaway_ramp().breakaway_force_n if speed_m_min == 0.0
             else drive_force_at_constant_speed_n(speed_m_min * M_MIN))
    return FrictionPoint(speed_m_min, force, time.perf_counter() - started)


def run_all(cases: Sequence[Case], config: MachineConfig, *, friction_speeds_m_min: Sequence[float],
            jobs: int = 2, progress: Callable[[int], object] | None = None) -> tuple[dict[str, CaseResult],
                                                                                     list[FrictionPoint]]:
    """Every case and friction measurement in `jobs` worker processes; `progress(n)` after each one."""
    results: dict[str, CaseResult] = {}
    friction: list[FrictionPoint] = []
    context = multiprocessing.get_context("fork")  # workers start in ms; each builds its own MuJoCo model
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        futures = [pool.submit(measure_friction, v) for v in friction_speeds_m_min]
        futures += [pool.submit(run_case, case, config) for case in cases]
        for future in as_completed(futures):
            value = future.result()
            if isinstance(value, CaseResult):
                results[value.case.key] = value
            else:
                friction.append(value)
            if progress is not None:
                progress(1)
    friction.sort(key=lambda p: p.speed_m_min)
    return {case.key: results[case.key] for case in cases}, friction  # in the order of `cases`
