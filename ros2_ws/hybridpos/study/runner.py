"""Batch-engine runs of study cases on a process pool (the paper and robustness studies share them).

Every case is one run of hybridpos.engine.run scored by hybridpos.scoring; friction measurements (Table 1) run
on the plant (sim_node.friction_measure). Workers are forked (they start in ms; each builds its own MuJoCo model).
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

from hybridpos import engine
from hybridpos.config import MachineConfig
from hybridpos.contract import NS_PER_S
from hybridpos.scoring import score_recording
from hybridpos.study.cases import M_MIN, Case, CaseResult, FrictionPoint, case_program
from sim_node.friction_measure import breakaway_ramp, drive_force_at_constant_speed_n


def run_case(case: Case, config: MachineConfig) -> CaseResult:
    """One case on the batch engine, scored (DESIGN §9); keeps the fine samples of the cutting window."""
    started = time.perf_counter()
    rec = engine.run(case_program(case, config), case.settings(), config).recording
    score = score_recording(rec)
    t_ns = rec.tcp_actual.times_ns
    sel = (t_ns >= score.window_start_s * NS_PER_S) & (t_ns <= score.window_end_s * NS_PER_S)
    use = score.scanner.use_pct[:2]
    return CaseResult(case, score.contour.max_m, score.contour.rms_m, score.contour_true.max_m,
                      score.scanner.saturation_time_s, max(u or 0.0 for u in use), time.perf_counter() - started,
                      t_ns[sel] / NS_PER_S, rec.tcp_true.points_m[sel], rec.tcp_actual.points_m[sel])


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
