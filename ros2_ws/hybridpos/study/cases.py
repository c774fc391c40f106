"""The paper study's cases and results (DESIGN §7 `study paper`): programs, strategies and constants of
Figs. 12–17 and Table 1 of the seed paper, and the records a run leaves for the figures and the report."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from compensator_node.strategy import StrategySettings
from hybridpos import programs
from hybridpos.config import MachineConfig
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
    variation: str = ""  # the machine's variation (a robustness study's scenario label); "" = as configured
    at_mm: tuple[float, float] = (0.0, 0.0)  # placement (hybridpos.programs): the start of the cut at the origin
    # (mousehole 80,0; corner 100,0) makes it cut from t = 0

    @property
    def key(self) -> str:
        shape = f"corner_r{self.radius_mm:g}" if self.program == "corner" else "mousehole"
        split = (f"_{self.cutoff_frequency_hz:g}hz" + (f"_order{self.filter_order}" if self.filter_order != 1 else "")
                 if self.strategy == "frequency_split" else "")
        variation = f"_{self.variation}" if self.variation else ""
        at = f"_at{self.at_mm[0]:g},{self.at_mm[1]:g}" if self.at_mm != (0.0, 0.0) else ""
        return (f"{shape}_f{self.feed_m_min:g}_{self.strategy}{split}{'_pre' if self.scanner_precompensation else ''}"
                f"{variation}{at}")

    def gcode(self) -> str:
        if self.program == "corner":
            assert self.radius_mm is not None
            return programs.corner_gcode(self.radius_mm, feed_m_min=self.feed_m_min, at_mm=self.at_mm)
        return programs.mousehole_gcode(feed_m_min=self.feed_m_min, at_mm=self.at_mm)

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
    path_deviation_m: float | None = None  # the axis command's largest distance from the geometry, if asked for


@dataclass(frozen=True)
class FrictionPoint:
    speed_m_min: float
    force_n: float
    wall_s: float


def case_program(case: Case, config: MachineConfig) -> Program:
    return parse_program(case.gcode(), f"{case.key}.ngc", travel=config.travel)



@dataclass
class StudyResult:
    results: dict[str, CaseResult]
    friction: list[FrictionPoint]
    identification_s: float
    runs_s: float
    figures_s: float = 0.0
    wall_s: float = 0.0
    files: list[Path] = field(default_factory=list)
