"""`hybridpos study paper`: the paper's Table 1 and Figs. 12–17 regenerated on the batch engine.

Cases (seed §2.4, programs from hybridpos.programs at the bridge centre, ideal scanner, sensor noise on):
  Table 1  friction measured on the plant (sim_node.friction_measure): breakaway in a slow force ramp
           (0 m/min) and the drive force at constant 13, 32.5, 65 m/min;
  Fig. 12  frequency_split 3 Hz, right-angle corners r = 2, 5, 10, 20 mm at 21 m/min;
  Fig. 13  frequency_split 1, 3 and 10 Hz, corner r = 18 mm at 21 m/min;
  Fig. 14  kalman_acc on the corners of Fig. 12;
  Fig. 15  kalman_acc, corner r = 18 mm at 21, 30, 40, 50 m/min;
  Fig. 16  mousehole at 21 m/min, frequency_split 3 Hz against kalman_acc;
  Fig. 17  mousehole R18 section, kalman_acc against kalman_current.
Every case is one batch-engine run (hybridpos.engine.run) scored by hybridpos.scoring; the runs and the
friction measurements go to a ProcessPoolExecutor. The machine line of a Kalman case is the run's own
tcp_true: the axes get the path under `none` and every kalman_* strategy, so it is the uncompensated
machine, and no separate `none` run is made (the paper's 2.5 mm is the mousehole Kalman run's tcp_true).
Kalman models come from the cache (compensator_node.model_cache.ensure_models identifies what is missing
first, in this process, before the pool starts).
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from compensator_node.strategies import StrategySettings
from hybridpos import programs
from hybridpos.config import MachineConfig
from hybridpos.contract import NS_PER_S
from trajectory_node.gcode import Program, parse_program

RADII_MM = (2.0, 5.0, 10.0, 20.0)
CUTOFFS_HZ = (1.0, 3.0, 10.0)
FEEDS_M_MIN = (21.0, 30.0, 40.0, 50.0)
TABLE_1 = ((0.0, 650.0), (13.0, 567.6), (32.5, 698.2), (65.0, 1019.4))  # m/min -> N (seed Table 1)
M_MIN = 1.0 / 60.0


@dataclass(frozen=True)
class Case:
    """One batch-engine run of the study."""

    figure: str  # "12" … "17"
    program: str  # "corner" | "mousehole"
    strategy: str
    feed_m_min: float = 21.0
    radius_mm: float | None = None  # corners
    cutoff_frequency_hz: float = 3.0  # frequency_split
    filter_order: int = 1  # frequency_split
    scanner_precompensation: bool = False  # needs a dynamic scanner in the config

    @property
    def key(self) -> str:
        shape = f"corner_r{self.radius_mm:g}" if self.program == "corner" else "mousehole"
        split = (f"_{self.cutoff_frequency_hz:g}hz" + (f"_order{self.filter_order}" if self.filter_order != 1 else "")
                 if self.strategy == "frequency_split" else "")
        return f"{shape}_f{self.feed_m_min:g}_{self.strategy}{split}{'_pre' if self.scanner_precompensation else ''}"

    def gcode(self) -> str:
        if self.program == "corner":
            assert self.radius_mm is not None
            return programs.corner_gcode(self.radius_mm, feed_m_min=self.feed_m_min)
        return programs.mousehole_gcode(feed_m_min=self.feed_m_min)

    def settings(self) -> StrategySettings:
        return StrategySettings(self.strategy, filter_order=self.filter_order,
                                cutoff_frequency_hz=self.cutoff_frequency_hz,
                                scanner_precompensation=self.scanner_precompensation)

    def run_command(self) -> str:
        """The same case through the ROS graph (the program written by the study next to the report)."""
        split = (f" --filter-order {self.filter_order} --cutoff-frequency-hz {self.cutoff_frequency_hz:g}"
                 if self.strategy == "frequency_split" else "")
        pre = " --scanner-precompensation" if self.scanner_precompensation else ""
        return f"hybridpos run programs/{self.key}.ngc --strategy {self.strategy}{split}{pre} --engine ros"


def paper_cases() -> list[Case]:
    """Every run of Figs. 12–17 once (Fig. 17's kalman_acc mousehole is Fig. 16's)."""
    cases = [Case("12", "corner", "frequency_split", radius_mm=r) for r in RADII_MM]
    cases += [Case("13", "corner", "frequency_split", radius_mm=18.0, cutoff_frequency_hz=f) for f in CUTOFFS_HZ]
    cases += [Case("14", "corner", "kalman_acc", radius_mm=r) for r in RADII_MM]
    cases += [Case("15", "corner", "kalman_acc", feed_m_min=f, radius_mm=18.0) for f in FEEDS_M_MIN]
    cases += [Case("16", "mousehole", "frequency_split"), Case("16", "mousehole", "kalman_acc"),
              Case("17", "mousehole", "kalman_current")]
    return cases


@dataclass(frozen=True)
class CaseResult:
    """A scored run and the cut's fine samples for the figures (positions in m, times in s)."""

    case: Case
    max_m: float
    rms_m: float
    max_true_m: float
    saturation_s: float
    scanner_use_pct: float  # largest |deflection| in x or y over the cut, % of the field
    wall_s: float
    t_s: np.ndarray
    tcp_true_m: np.ndarray
    tcp_actual_m: np.ndarray


@dataclass(frozen=True)
class FrictionPoint:
    speed_m_min: float
    force_n: float
    wall_s: float


def case_program(case: Case, config: MachineConfig) -> Program:
    return parse_program(case.gcode(), f"{case.key}.ngc", travel=config.travel)


def run_case(case: Case, config: MachineConfig) -> CaseResult:
    """One case on the batch engine, scored (DESIGN §9); keeps the fine samples of the cutting window."""
    from hybridpos import engine
    from hybridpos.scoring import score_recording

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
    from sim_node.friction_measure import breakaway_ramp, drive_force_at_constant_speed_n

    started = time.perf_counter()
    force = (breakaway_ramp().breakaway_force_n if speed_m_min == 0.0
             else drive_force_at_constant_speed_n(speed_m_min * M_MIN))
    return FrictionPoint(speed_m_min, force, time.perf_counter() - started)


@dataclass
class StudyResult:
    results: dict[str, CaseResult]
    friction: list[FrictionPoint]
    identification_s: float
    runs_s: float
    figures_s: float = 0.0
    wall_s: float = 0.0
    files: list[Path] = field(default_factory=list)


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


def study_paper(out_dir: Path, config: MachineConfig, *, cases: Sequence[Case] | None = None,
                friction_speeds_m_min: Sequence[float] = tuple(v for v, _ in TABLE_1), jobs: int = 2,
                show_progress: bool = True, log: Callable[[str], object] = print) -> StudyResult:
    """The whole study: models, runs in parallel with a progress bar, figures, programs and report.md."""
    from tqdm import tqdm

    from compensator_node.model_cache import ensure_models
    from hybridpos.study_figures import write_figures
    from hybridpos.study_report import write_report

    started = time.perf_counter()
    cases = paper_cases() if cases is None else list(cases)
    for strategy in sorted({c.strategy for c in cases}):
        ensure_models(config, strategy, progress=log)
    identified = time.perf_counter()
    total = len(cases) + len(friction_speeds_m_min)
    with tqdm(total=total, desc="study paper", unit="run", disable=not show_progress) as bar:
        results, friction = run_all(cases, config, friction_speeds_m_min=friction_speeds_m_min, jobs=jobs,
                                    progress=bar.update)
    ran = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "programs").mkdir(exist_ok=True)
    for case in cases:
        (out_dir / "programs" / f"{case.key}.ngc").write_text(case.gcode())
    study = StudyResult(results, friction, identified - started, ran - identified)
    study.files = write_figures(study, config, out_dir)
    study.figures_s = time.perf_counter() - ran
    study.wall_s = time.perf_counter() - started
    study.files.append(write_report(study, config, out_dir, jobs=jobs))
    return study
