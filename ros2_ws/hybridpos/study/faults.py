"""Fault studies (DESIGN §10): one injected fault per run, what the run made of it.

A case is one `faults:` entry (signal, axis, kind, value, start, duration) on a program under one strategy, run
on the batch engine through the same path as `hybridpos run --engine batch --bag`: the run (a controlled stop
included), its bag written and read back, the score of what the bag holds. A row says whether the run hung
(it cannot on the batch engine: every case returns), its exit code (0 completed or degraded, 1 failed), whether
the bag reads back with every cycle up to its end or its stop, the outcome, the fault as detected and its
latency, and the max contour error beside the same run without the fault.

`MATRIX_VALUES` are the fault sizes of the matrix: large enough to matter for the cut (a bias of a few times the
sensor's noise is absorbed by the filter's own bias state and shows nothing), in SI units per signal.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from compensator_node.strategy import StrategySettings
from hybridpos import contract, engine
from hybridpos.bagexport import write_bag
from hybridpos.bagio import load_recording, open_bag, stamp_gaps
from hybridpos.config import FAULT_KINDS, MachineConfig, load_config
from hybridpos.errors import BagError
from hybridpos.programs import shipped_programs
from hybridpos.run_integrity import run_integrity
from hybridpos.scoring import score_recording

MOUSEHOLE = "mousehole.ngc"  # a shipped program (hybridpos.programs), 21 m/min
NOTCH_BOTTOM_S = 0.55  # the mousehole at 21 m/min reaches the bottom of the R18 notch (mid-notch)
NAN_DURATION_S = 0.02
SENSOR_SIGNALS = ("linear_scale", "accelerometer", "drive_current")
MATRIX_VALUES: dict[str, dict[str, float]] = {  # kind -> value per signal (m, m/s², A; gain 1; delay s)
    "linear_scale": {"bias": 50e-6, "drift": 5e-3, "spike": 100e-6, "gain": 0.01, "delay": 0.005},
    "accelerometer": {"bias": 5.0, "drift": 50.0, "spike": 50.0, "gain": 0.5, "delay": 0.005},
    "drive_current": {"bias": 20.0, "drift": 200.0, "spike": 50.0, "gain": 0.5, "delay": 0.005},
}


@dataclass(frozen=True)
class FaultCase:
    signal: str
    axis: str
    kind: str
    value: float | None = None
    start_s: float = NOTCH_BOTTOM_S
    duration_s: float | None = None

    def scenario(self) -> dict[str, Any]:
        """The `faults:` entry of this case."""
        entry = {"signal": self.signal, "axis": self.axis, "kind": self.kind, "start_s": self.start_s}
        return {**entry, **({"value": self.value} if self.value is not None else {}),
                **({"duration_s": self.duration_s} if self.duration_s is not None else {})}

    @property
    def label(self) -> str:
        value = "" if self.value is None else f" {self.value:g}"
        span = "" if self.duration_s is None else f" for {self.duration_s * 1e3:g} ms"
        return f"{self.signal} {self.axis} {self.kind}{value}{span}"


@dataclass(frozen=True)
class FaultRow:
    case: str
    strategy: str
    exit_code: int  # 0 completed or degraded, 1 failed (DESIGN §7, §10)
    outcome: str
    run_complete: bool
    bag_readable: bool
    cycles_in_bag: int
    cycles_expected: int  # to the end, or to the stop
    nothing_lost: bool  # every per-cycle topic holds every cycle up to the end or the stop
    detected_as: str  # "signal axis kind" of the first matching fault status, "" when not detected
    reported: str  # every fault status of the run, "signal axis kind level"; "" for none
    latency_s: float | None
    max_contour_um: float | None  # None when the run stopped before its cut was scored
    nominal_um: float | None
    message: str


def matrix_cases(axes: Sequence[str] = ("x",)) -> list[FaultCase]:
    """Every fault kind on every sensor signal of `axes`, and the stuck scanner axis."""
    cases = []
    for axis in axes:
        for signal in SENSOR_SIGNALS:
            for kind in FAULT_KINDS:
                cases.append(FaultCase(signal, axis, kind, MATRIX_VALUES[signal].get(kind),
                                       duration_s=NAN_DURATION_S if kind == "nan" else None))
        cases.append(FaultCase("scanner", axis, "stuck"))
    return cases


def fault_config(base: MachineConfig, case: FaultCase | None) -> MachineConfig:
    """`base` with the case's fault as its scenario (validated by the config loader)."""
    if case is None:
        return base
    return base.model_copy(update={"faults": load_config(overrides={"faults": [case.scenario()]}).faults})


def run_case(case: FaultCase | None, settings: StrategySettings, config: MachineConfig,
             nominal_um: float | None = None, program_name: str = MOUSEHOLE) -> FaultRow:
    """One run of `case` (None: fault-free) on the shipped program `program_name`, its bag written, read back
    and scored."""
    with tempfile.TemporaryDirectory(prefix="hybridpos-fault-") as tmp:
        program = Path(tmp) / program_name
        program.write_text(shipped_programs()[program_name])
        bag = Path(tmp) / "run.mcap"
        try:
            result, exit_code = engine.run(program, settings, fault_config(config, case)), 0
        except engine.StoppedRun as exc:
            result, exit_code = exc.result, 1
        write_bag(result.recording, bag, program_file=program, config=fault_config(config, case))
        info = open_bag(bag)
        recording = load_recording(bag)
        period = recording.control_period_ns
        counts = {t.name: info.topics[t.name].count for t in contract.PER_CYCLE_TOPICS}
        lost = any(stamp_gaps(info.topics[t.name].stamps_ns, period) for t in contract.PER_CYCLE_TOPICS)
        integrity = run_integrity(recording)  # from the bag as read back, also when nothing was cut yet
        try:
            contour_um: float | None = score_recording(recording).contour.max_m * 1e6
        except BagError:  # stopped before the setpoint reached the cut
            contour_um = None
    first = next((f for f in integrity.faults if case and (f.signal, f.axis) == (case.signal, case.axis)), None)
    injected = integrity.faults_injected
    return FaultRow(
        case=case.label if case else "none", strategy=settings.strategy, exit_code=exit_code,
        outcome=integrity.outcome, run_complete=integrity.run_complete, bag_readable=True,
        cycles_in_bag=min(counts.values()), cycles_expected=result.cycles,
        nothing_lost=not lost and min(counts.values()) == result.cycles,
        detected_as=f"{first.signal} {first.axis} {first.kind}" if first else "",
        reported="; ".join(f"{f.signal} {f.axis} {f.kind} {'ERROR' if f.level >= 2 else 'WARN'}"
                           for f in integrity.faults),
        latency_s=injected[0].latency_s if injected else None,
        max_contour_um=contour_um, nominal_um=nominal_um,
        message=result.recording.metadata.get("outcome_message", ""))
