"""Slow tier of the faults: the full fault matrix, the targets with noise on and off, and no fault on any fault-free
run of the variation study or of the off-centre programs (models from the cache, identified first when it lacks
them)."""

from __future__ import annotations

import pytest

from compensator_node.strategy import StrategySettings
from hybridpos import engine
from hybridpos.bench.accuracy_faults import accuracy_rows_faults, fault_matrix_rows
from hybridpos.bench.accuracy_scheduled import CASES, ROW_Y_M
from hybridpos.bench.accuracy_scheduled import case_program as placed_program
from hybridpos.config import load_config
from hybridpos.model_cache import ensure_models
from hybridpos.run_integrity import run_integrity
from hybridpos.study.cases import case_program
from hybridpos.study.robustness import Variation, study_groups
from scanner_node.scanner import STUCK_TOLERANCE_M

UNUSED = {"kalman_acc": "drive_current", "kalman_current": "accelerometer"}
HARMLESS = 2.0  # × the fault-free run's max contour error: a fault that costs less may be absorbed unreported


@pytest.mark.slow
def test_every_fault_kind_on_every_signal_and_axis_ends_as_documented() -> None:
    rows = fault_matrix_rows(axes=("x", "y", "z"))
    assert len(rows) == 2 * 3 * 22
    for r in rows:
        label = f"{r['strategy']}: {r['case']}"
        assert r["bag_readable"] and r["nothing_lost"], label  # every cycle up to the end or the stop
        assert r["exit_code"] == (1 if r["outcome"] == "failed" else 0), label
        assert r["run_complete"] == (r["outcome"] != "failed"), label
        if r["outcome"] == "degraded":
            assert "ERROR" in r["reported"], label  # degraded only after a fault left out (maybe another row's)
        harmful = r["max_contour_um"] is not None and r["max_contour_um"] > HARMLESS * r["nominal_um"]
        if harmful:
            assert r["detected_as"], f"{label}: {r['max_contour_um']:.0f} µm and not reported"
        signal, axis, kind = r["case"].split()[:3]
        if signal == UNUSED[r["strategy"]]:  # the strategy does not read it: nothing changes
            assert (r["outcome"], r["detected_as"], r["max_contour_um"]) == ("completed", "", r["nominal_um"]), label
        if signal == "scanner" and (axis in "xy" or r["outcome"] == "failed"):
            assert r["outcome"] == "failed" and r["latency_ms"] <= 20.0, label
        elif signal == "scanner":  # z: kalman_acc's command moves 0.09 µm after mid-notch, below the head's tolerance
            assert (r["outcome"], r["reported"]) == ("completed", ""), label  # of STUCK_TOLERANCE_M: nothing to see
            assert abs(r["max_contour_um"] - r["nominal_um"]) <= STUCK_TOLERANCE_M * 1e6, label  # and nothing lost
        if kind == "nan" and signal != UNUSED[r["strategy"]]:
            assert r["detected_as"] == f"{signal} {axis} nan" and r["latency_ms"] == 0.0, label


@pytest.mark.slow
def test_the_fault_targets_hold_with_noise_on_and_off() -> None:
    rows = accuracy_rows_faults()
    failed = [(r["case"], r["sensors"], r["ours_um"], r["latency_ms"], r["outcome"]) for r in rows
              if not r["met_required"]]
    assert failed == []


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["kalman_acc", "kalman_acc_adaptive", "kalman_current", "kalman_current_adaptive"])
def test_no_fault_is_reported_on_any_fault_free_run_of_the_variation_study(strategy: str) -> None:
    """Every machine and program of `hybridpos study robustness` (the mode ramp during the cut included), and the
    nominal machine with sensor noise off: model mismatch is model health, never a fault."""
    config = load_config()
    quiet = load_config(overrides={"sensors": {"noise_enabled": False}})
    groups = [*study_groups(config, (strategy,)), *study_groups(quiet, (strategy,), [Variation("", 0)])]
    reported = []
    for machine in (config, quiet):
        ensure_models(machine, strategy)
    for cases, machine in groups:
        for case in cases:
            recording = engine.run(case_program(case, machine), StrategySettings(strategy), machine).recording
            integrity = run_integrity(recording)
            if integrity.faults or integrity.outcome != "completed":
                reported.append((case.key, machine.sensors.noise_enabled, integrity.outcome,
                                 [f"{f.signal} {f.axis} {f.kind}" for f in integrity.faults]))
    assert reported == []


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["kalman_acc", "kalman_acc_scheduled", "kalman_current",
                                      "kalman_current_scheduled"])
def test_no_fault_is_reported_on_the_fault_free_off_centre_programs(strategy: str) -> None:
    """The mousehole at 21 m/min and the r18 corner at 50 m/min at y = ±0.8 m (`bench accuracy` scheduled): off the
    bridge centre the machine differs most from the fixed models (there the scale jump test once tripped)."""
    config = load_config()
    ensure_models(config, strategy)
    reported = []
    for case in CASES:
        for y_m in ROW_Y_M:
            program = placed_program(case, y_m, config)
            integrity = run_integrity(engine.run(program, StrategySettings(strategy), config).recording)
            if integrity.faults or integrity.outcome != "completed":
                faults = [f"{f.signal} {f.axis} {f.kind}" for f in integrity.faults]
                reported.append((case, y_m, integrity.outcome, faults))
    assert reported == []

