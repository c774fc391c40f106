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
Kalman models come from the cache (hybridpos.model_cache.ensure_all identifies what is missing first, on a
pool of the same size, before the runs start).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path

from tqdm import tqdm

from hybridpos.config import MachineConfig
from hybridpos.model_cache import ensure_all
from hybridpos.study.cases import TABLE_1, Case, StudyResult, paper_cases
from hybridpos.study.paper_figures import write_figures
from hybridpos.study.paper_report import write_report
from hybridpos.study.runner import run_all


def study_paper(out_dir: Path, config: MachineConfig, *, cases: Sequence[Case] | None = None,
                friction_speeds_m_min: Sequence[float] = tuple(v for v, _ in TABLE_1), jobs: int = 2,
                show_progress: bool = True, log: Callable[[str], object] = print) -> StudyResult:
    """The whole study: models, runs in parallel with a progress bar, figures, programs and report.md."""
    started = time.perf_counter()
    cases = paper_cases() if cases is None else list(cases)
    ensure_all(config, sorted({c.strategy for c in cases}), progress=log, workers=jobs)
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
