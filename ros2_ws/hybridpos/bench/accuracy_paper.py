"""Rows of the paper-case accuracy table (`hybridpos bench accuracy`): the paper's cases on the batch engine.

Every case runs through hybridpos.engine.run on the reference plant with the ideal scanner and sensor noise on
(the configuration's fixed seed), at the bridge centre, and is scored by hybridpos.scoring.score_recording: the
maximum XY contour error of /tcp/actual over the cutting time (DESIGN §9). Beside each row stands the same
program run with strategy `none` (the uncompensated structure). A case whose planned path reduces the
programmed feed anywhere (`PlannedPath.feed_reductions`) is not the paper's case: it is not scored and fails.
The focus error (max |z| of the TCP off the programmed height, `focus µm`) is judged too: a bounded row whose
compensation moves the focus more than `FOCUS_ALLOWANCE_M` beyond the uncompensated run's fails. z stands still in
these programs, and kalman_current used to move the focus 44.75 µm on the mousehole with a 43.7 µm contour that
passed (compensator_node.stribeck_fit: the standstill).

Required and stretch limits are the project's accuracy targets; `none` is the calibration row (2.5 mm ± 20 %), and the
second-order frequency split is reported without a limit (its ≈ 28 mm lag exceeds the ±20 mm field).
Each row is a bound row of hybridpos.bench.bounds (`met_required`, `label`, `measured`, `required`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from compensator_node.strategy import StrategySettings
from hybridpos import engine
from hybridpos.config import MachineConfig, load_config
from hybridpos.model_cache import ensure_models
from hybridpos.programs import corner_gcode, mousehole_gcode
from hybridpos.scoring import Score, score_recording
from hybridpos.study.cases import Case
from trajectory_node.gcode import Program, parse_program
from trajectory_node.planner import plan_path

UM = 1e-6
FOCUS_ALLOWANCE_M = 1e-6  # the scanner's own position-error tolerance (scanner_node.scanner.STUCK_TOLERANCE_M)


@dataclass(frozen=True)
class AccuracyCase:
    case: str
    program: str  # program file name; its text comes from hybridpos.programs
    strategy: StrategySettings
    paper: str
    required: str
    required_m: float | None  # upper limit (None: reported only)
    stretch_m: float | None
    lower_m: float | None = None  # calibration row: lower limit as well

    @property
    def stretch(self) -> str:
        return "" if self.stretch_m is None else f"<= {self.stretch_m / UM:g} µm"


def _program_text(name: str) -> str:
    if name == "mousehole.ngc":
        return mousehole_gcode(21.0)
    radius, _, feed = name.removeprefix("corner_r").removesuffix(".ngc").partition("_f")
    return corner_gcode(float(radius), feed_m_min=float(feed or 21.0))


def paper_cases() -> tuple[AccuracyCase, ...]:
    """The paper's cases (Figs. 12-17 and the calibration row), in the table's order."""
    split = StrategySettings("frequency_split", filter_order=1, cutoff_frequency_hz=3.0)
    acc, current = StrategySettings("kalman_acc"), StrategySettings("kalman_current")
    cases = [
        AccuracyCase("mousehole 21 m/min", "mousehole.ngc", StrategySettings("none"), "2.5 mm",
                     "calibration ±20 %", 3000 * UM, None, lower_m=2000 * UM),
        AccuracyCase("mousehole 21 m/min", "mousehole.ngc", split, "870 µm (Fig. 16)", "<= 1000 µm",
                     1000 * UM, 870 * UM),
        AccuracyCase("mousehole 21 m/min", "mousehole.ngc",
                     StrategySettings("frequency_split", filter_order=2, cutoff_frequency_hz=3.0),
                     "(not in the paper)", "reported", None, None),
        AccuracyCase("mousehole 21 m/min", "mousehole.ngc", acc, "60 µm (Fig. 16), 19 µm (Fig. 17)", "<= 20 µm",
                     20 * UM, 10 * UM),
        AccuracyCase("mousehole 21 m/min", "mousehole.ngc", current, "190 µm (Fig. 17)", "<= 190 µm",
                     190 * UM, 50 * UM),
    ]
    cases += [AccuracyCase(f"corner r = {r} mm, 21 m/min", f"corner_r{r}.ngc", acc, '"good accuracy" (Fig. 14)',
                           "<= 30 µm", 30 * UM, 15 * UM) for r in (2, 5, 10, 20)]
    cases.append(AccuracyCase("corner r = 18 mm, 50 m/min", "corner_r18_f50.ngc", acc, '"possible" (Fig. 15)',
                              "<= 150 µm", 150 * UM, 50 * UM))
    return tuple(cases)


def paper_case_of(case: Case) -> AccuracyCase | None:
    """The case of this table with the same program, feed and strategy as a study case (its limits apply to it),
    or None."""
    feed = "" if case.feed_m_min == 21.0 else f"_f{case.feed_m_min:g}"
    program = "mousehole.ngc" if case.program == "mousehole" else f"corner_r{case.radius_mm:g}{feed}.ngc"
    return next((c for c in paper_cases() if c.program == program and c.strategy == case.settings()), None)


def _label(s: StrategySettings) -> str:
    if s.strategy == "frequency_split":
        return f"frequency_split order {s.filter_order}, {s.cutoff_frequency_hz:g} Hz"
    return s.strategy


def accuracy_config() -> MachineConfig:
    """The reference machine with the ideal scanner and sensor noise on (the configuration's seed)."""
    return load_config(overrides={"scanner": {"mode": "ideal"}, "sensors": {"noise_enabled": True}})


def _run(program: Program, settings: StrategySettings, config: MachineConfig) -> Score:
    result = engine.run(program, settings, config)
    return score_recording(result.recording)


def _row(case: AccuracyCase, score: Score | None, uncompensated: Score | None, reductions: list[str]
         ) -> dict[str, Any]:
    row: dict[str, Any] = {"case": case.case, "strategy": _label(case.strategy), "paper": case.paper,
                           "label": f"{case.case}, {_label(case.strategy)}", "measured": "not run",
                           "required": case.required, "stretch": case.stretch,
                           "required_um": None if case.required_m is None else case.required_m / UM,
                           "stretch_um": None if case.stretch_m is None else case.stretch_m / UM,
                           "ours_um": None, "uncompensated_um": None if uncompensated is None
                           else uncompensated.contour.max_m / UM, "focus_um": None, "scanner_saturation_s": None,
                           "note": ""}
    if reductions:
        row.update(result="FAIL", met_required=False, met_stretch=False, measured="not run (feed reduced)",
                   note="not the paper's case, feed reduced: " + "; ".join(reductions))
        return row
    assert score is not None and uncompensated is not None
    ours, focus = score.contour.max_m, score.focus.max_m
    row.update(ours_um=ours / UM, measured=f"{ours / UM:.1f} µm", focus_um=focus / UM,
               scanner_saturation_s=score.scanner.saturation_time_s)
    focus_added = focus > uncompensated.focus.max_m + FOCUS_ALLOWANCE_M
    if case.required_m is None:
        row.update(result="reported", met_required=None, met_stretch=None)
    else:
        met = ours <= case.required_m and (case.lower_m is None or ours >= case.lower_m) and not focus_added
        stretch = met and case.stretch_m is not None and ours <= case.stretch_m
        row.update(result="pass (stretch)" if stretch else ("pass" if met else "FAIL"), met_required=met,
                   met_stretch=stretch if case.stretch_m is not None else None)
    notes = []
    if focus_added:
        row["measured"] += f", focus {focus / UM:.1f} µm (machine alone {uncompensated.focus.max_m / UM:.1f} µm)"
        notes.append(f"the compensation moves the focus {focus / UM:.1f} µm off, the machine alone "
                     f"{uncompensated.focus.max_m / UM:.1f} µm (allowed: {FOCUS_ALLOWANCE_M / UM:g} µm more)")
    if score.scanner.saturation_time_s > 0:
        notes.append(f"scanner field saturated for {score.scanner.saturation_time_s * 1e3:.0f} ms")
    row["note"] = "; ".join(notes)
    return row


def accuracy_rows(config: MachineConfig | None = None, cases: tuple[AccuracyCase, ...] | None = None,
                  progress: Callable[[str], None] = lambda message: None) -> list[dict[str, Any]]:
    """Run and score every case (default: `paper_cases()` on `accuracy_config()`); one dict per row.

    Kalman models come from the cache of `config` (identified first when missing, as `run` does).
    """
    config = accuracy_config() if config is None else config
    cases = paper_cases() if cases is None else cases
    uncompensated: dict[str, Score] = {}
    rows = []
    for case in cases:
        program = parse_program(_program_text(case.program), case.program, travel=config.travel)
        reductions = [r.describe() for r in plan_path(program, config.path_limits).feed_reductions]
        if case.program not in uncompensated and not reductions:
            progress(f"{case.program}: none")
            uncompensated[case.program] = _run(program, StrategySettings("none"), config)
        score = None
        if not reductions:
            progress(f"{case.program}: {_label(case.strategy)}")
            ensure_models(config, case.strategy.strategy, progress=progress)
            score = _run(program, case.strategy, config)
        rows.append(_row(case, score, uncompensated.get(case.program), reductions))
    return rows


def _um(value: float | None) -> str:
    return "—" if value is None else f"{value:.1f}"


def render_accuracy(rows: list[dict[str, Any]]) -> str:
    """The rows as a fixed-width text table (µm), notes below it."""
    head = ("case", "strategy", "paper", "required", "stretch", "ours µm", "uncomp. µm", "focus µm", "result")
    body = [(r["case"], r["strategy"], r["paper"], r["required"], r["stretch"], _um(r["ours_um"]),
             _um(r["uncompensated_um"]), _um(r["focus_um"]), r["result"]) for r in rows]
    widths = [max(len(str(line[i])) for line in (head, *body)) for i in range(len(head))]
    right = {5, 6, 7}

    def line(cells: tuple[str, ...]) -> str:
        return "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))

    out = [line(head), "  ".join("-" * w for w in widths), *(line(b) for b in body)]
    notes = [f"row {i + 1} ({r['case']}, {r['strategy']}): {r['note']}" for i, r in enumerate(rows) if r["note"]]
    return "\n".join(out + ([""] + notes if notes else [])) + "\n"

