"""`hybridpos bench realtime`: the ROS graph in `--mode realtime` (recorder on), paced to the wall clock.

Per case: cycle lateness (ms behind each cycle's due time, p50/p99/max) as sim_node sent the cycles (its
final `realtime` status, sim_node.realtime) and as the recorder received /clock (receive time of /clock k
minus that of /clock 1 minus (k − 1)·T), deadline misses (commands that came too late and were held), the lag in
cycles, the verdict and the contour error of the run. Required (bound rows): the run is honest, i.e. its
verdict is an ERROR exactly when its lag exceeded max_lag_cycles, never a clean result while behind. Reported
against the stretch goal: misses <= 1 % and lag <= max_lag_cycles.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from compensator_node.strategy import StrategySettings
from hybridpos.bagio import load_recording
from hybridpos.bench.bounds import judge
from hybridpos.bench.graph_speed import clock_receive_times_s
from hybridpos.config import PROGRAM_DIR, MachineConfig, load_config
from hybridpos.programs import corner_gcode
from hybridpos.realtime_status import FELL_BEHIND_LEVEL, realtime_status
from hybridpos.rosengine import run_ros
from hybridpos.scoring import score_recording

STRETCH_MISS_PERCENT = 1.0
LONG_PROGRAM_LEG_MM = 170.0  # the corner at 1 m/min: a program of about 20 s


def _cases(tmp: Path) -> list[tuple[str, Path]]:
    long_program = tmp / "corner_r10_20s.ngc"
    long_program.write_text(corner_gcode(10.0, feed_m_min=1.0, leg_mm=LONG_PROGRAM_LEG_MM))
    return [("corner r10", PROGRAM_DIR / "corner_r10.ngc"), ("mousehole", PROGRAM_DIR / "mousehole.ngc"),
            ("corner r10, 20 s", long_program)]


def bench_realtime_case(label: str, program: Path, config: MachineConfig, strategy: str = "frequency_split"
                        ) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "realtime.mcap"
        run_ros(program, StrategySettings(strategy), config, bag_path=bag, mode="realtime")
        recording = load_recording(bag)
        clock_s = np.array(clock_receive_times_s(bag))
    status = realtime_status(recording)
    period_s = config.timing.control_period_s
    paced_s = clock_s[1:]  # /clock 0 goes out at matching; the pacing starts when cycle 0's command is in
    received_late_ms = 1e3 * np.maximum(paced_s - paced_s[0] - np.arange(len(paced_s)) * period_s, 0.0)
    values = status.values if status else {}
    cycles = int(values.get("cycles", 0))
    misses = int(values.get("deadline_misses", 0))
    lag = int(values.get("max_lag_cycles_seen", 0))
    allowed = config.timing.max_lag_cycles
    honest = status is not None and (status.level == FELL_BEHIND_LEVEL) == (lag > allowed)
    score = score_recording(recording)
    return {
        "program": program.name, "strategy": strategy, "cycles": cycles,
        "verdict": {"level": status.level if status else None, "message": status.message if status else "none"},
        "sent_late_ms": {k: float(values.get(f"late_{k}_ms", "nan")) for k in ("p50", "p99", "max")},
        "received_late_ms": {k: round(float(v), 3) for k, v in zip(
            ("p50", "p99", "max"), np.percentile(received_late_ms, [50, 99, 100]))},
        "deadline_misses": misses, "miss_percent": round(100 * misses / max(cycles, 1), 2),
        "max_lag_cycles_seen": lag, "max_lag_cycles": allowed,
        "contour_max_um": round(score.contour.max_m * 1e6, 1),
        "required": [{"label": f"{label}: behind ⇒ never a clean result", "measured":
                      f"lag {lag} cycles, level {status.level if status else 'none'}",
                      "required": f"level {FELL_BEHIND_LEVEL} exactly when lag > {allowed}", "met_required": honest},
                     judge(f"{label}: deadline misses (stretch <= {STRETCH_MISS_PERCENT:g} %)",
                           100 * misses / max(cycles, 1), unit="%", digits=2),
                     judge(f"{label}: lag behind the wall clock (stretch <= {allowed})", lag, unit="cycles",
                           digits=0)]}


def bench_realtime(config: MachineConfig | None = None) -> dict[str, Any]:
    config = config or load_config()
    with tempfile.TemporaryDirectory() as tmp:
        return {label: bench_realtime_case(label, program, config) for label, program in _cases(Path(tmp))}
