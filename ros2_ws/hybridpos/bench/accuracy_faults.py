"""The fault targets (`hybridpos bench accuracy` tables `faults` and `fault_matrix`; `hybridpos bench faults`
runs these two alone).

Mousehole at 21 m/min on the batch engine, the fault starting mid-notch (0.55 s), each case with its bag
written, read back and scored (hybridpos.study.faults), with sensor noise on and with noise off (the accelerometer
quantised to its 20 bits either way). Rows in the format of hybridpos.bench.accuracy_paper (`required_um`,
`met_required`, `met_stretch`, ...); a case must also end with the outcome it names. Every row is a bound row
(hybridpos.bench.bounds); a matrix row's bound is the documented end: no hang, a readable bag with every cycle up
to the end or the stop, exit 1 exactly when the outcome is `failed`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from compensator_node.strategy import StrategySettings
from hybridpos.config import MachineConfig, load_config
from hybridpos.model_cache import ensure_models
from hybridpos.study.faults import FaultCase, FaultRow, matrix_cases, run_case

SENSOR_CASES = {"noise on": {}, "noise off, quantised": {"sensors": {"noise_enabled": False}}}


@dataclass(frozen=True)
class FaultTarget:
    name: str
    case: FaultCase
    strategy: str
    outcomes: tuple[str, ...]  # the outcomes that are right
    required_um: float | None  # absolute limit, or (relative) × nominal below
    stretch_um: float | None
    relative: bool = False  # limits are factors of the fault-free run's max contour
    required_latency_ms: float | None = None
    stretch_latency_ms: float | None = None
    must_report: bool = False


TARGETS = (
    FaultTarget("accelerometer x stuck to the end", FaultCase("accelerometer", "x", "stuck"), "kalman_acc",
                ("degraded",), 250.0, 50.0, required_latency_ms=20.0, stretch_latency_ms=5.0, must_report=True),
    FaultTarget("accelerometer y bias step 0.5 m/s²", FaultCase("accelerometer", "y", "bias", 0.5), "kalman_acc",
                ("completed", "degraded"), 20.0, 12.0),
    FaultTarget("linear scale x NaN for 20 ms", FaultCase("linear_scale", "x", "nan", duration_s=0.02), "kalman_acc",
                ("completed", "degraded"), 100.0, 20.0, must_report=True),
    FaultTarget("drive current x spike +50 A", FaultCase("drive_current", "x", "spike", 50.0), "kalman_current",
                ("completed", "degraded"), 2.0, 1.2, relative=True),
)


def _judge(target: FaultTarget, row: FaultRow) -> dict[str, Any]:
    nominal = row.nominal_um or 0.0
    required = target.required_um * nominal if target.relative and target.required_um else target.required_um
    stretch = target.stretch_um * nominal if target.relative and target.stretch_um else target.stretch_um
    latency_ms = None if row.latency_s is None else row.latency_s * 1e3
    ours = row.max_contour_um
    base = (row.outcome in target.outcomes and ours is not None and required is not None and ours <= required
            and (not target.must_report or bool(row.detected_as)) and row.nothing_lost)
    met = base and (target.required_latency_ms is None or (latency_ms is not None
                                                            and latency_ms <= target.required_latency_ms))
    met_stretch = met and stretch is not None and ours is not None and ours <= stretch and (
        target.stretch_latency_ms is None or (latency_ms is not None and latency_ms <= target.stretch_latency_ms))
    limits = (f"outcome {' or '.join(target.outcomes)}, <= {required:.1f} µm"
              + (f", detected <= {target.required_latency_ms:g} ms" if target.required_latency_ms else "")
              + (", reported" if target.must_report else ""))
    latency = "" if latency_ms is None else f" after {latency_ms:.0f} ms"
    measured = f"{_um(ours)}, {row.outcome}, " + (f"detected{latency} as {row.detected_as}" if row.detected_as
                                                   else "not reported")
    return {"label": target.name, "measured": measured, "required": limits,
            "required_um": required, "stretch_um": stretch, "ours_um": ours,
            "nominal_um": row.nominal_um, "latency_ms": latency_ms, "required_latency_ms": target.required_latency_ms,
            "stretch_latency_ms": target.stretch_latency_ms, "outcome": row.outcome, "detected": row.detected_as,
            "exit_code": row.exit_code, "met_required": met, "met_stretch": met_stretch,
            "result": "pass (stretch)" if met_stretch else ("pass" if met else "FAIL"), "note": row.message}


def _um(value: float | None) -> str:
    return "not scored" if value is None else f"{value:.1f} µm"


def _config(sensors: str) -> MachineConfig:
    return load_config(overrides=SENSOR_CASES[sensors] or None)


def accuracy_rows_faults(progress: Callable[[str], None] = lambda message: None) -> list[dict[str, Any]]:
    """One row per target and sensor case (models from the cache of each configuration, identified when missing)."""
    rows = []
    for sensors in SENSOR_CASES:
        config = _config(sensors)
        nominal: dict[str, float | None] = {}
        for target in TARGETS:
            settings = StrategySettings(target.strategy)
            if target.strategy not in nominal:
                ensure_models(config, target.strategy, progress=progress)
                progress(f"faults, {sensors}: {target.strategy} fault-free")
                nominal[target.strategy] = run_case(None, settings, config).max_contour_um
            progress(f"faults, {sensors}: {target.name}")
            row = run_case(target.case, settings, config, nominal[target.strategy])
            judged = _judge(target, row)
            judged["label"] = f"{target.name}, {target.strategy}, {sensors}"
            rows.append({"case": target.name, "strategy": target.strategy, "sensors": sensors, **judged})
    return rows


def fault_matrix_rows(axes: tuple[str, ...] = ("x",), strategies: tuple[str, ...] = ("kalman_acc", "kalman_current"),
                      config: MachineConfig | None = None,
                      progress: Callable[[str], None] = lambda message: None) -> list[dict[str, Any]]:
    """Every fault kind × signal of `axes` × strategy (hybridpos.study.faults.matrix_cases), noise on."""
    config = load_config() if config is None else config
    rows = []
    for strategy in strategies:
        settings = StrategySettings(strategy)
        ensure_models(config, strategy, progress=progress)
        nominal = run_case(None, settings, config).max_contour_um
        for case in matrix_cases(axes):
            progress(f"fault matrix: {strategy}, {case.label}")
            row = run_case(case, settings, config, nominal)
            documented = (row.bag_readable and row.nothing_lost
                          and row.exit_code == (1 if row.outcome == "failed" else 0)
                          and row.run_complete == (row.outcome != "failed"))
            rows.append({**vars(row), "latency_ms": None if row.latency_s is None else row.latency_s * 1e3,
                         "label": f"{strategy}: {case.label}",
                         "measured": f"exit {row.exit_code}, {row.outcome}, nothing lost: {row.nothing_lost}",
                         "required": "bag readable, nothing lost, exit 1 exactly when failed",
                         "met_required": documented})
    return rows


def bench_faults() -> dict[str, Any]:
    """`hybridpos bench faults`: the two fault tables of `bench accuracy` alone."""
    from hybridpos.bench.accuracy import bench_accuracy

    return bench_accuracy(("faults", "fault_matrix"))


def render(result: dict[str, Any]) -> str:
    from hybridpos.bench.accuracy import render as render_accuracy

    return render_accuracy(result)
