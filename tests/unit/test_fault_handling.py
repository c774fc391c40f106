"""Faults on the batch engine, the representative cases of CI: a fault-free run on the nominal and on varied
machines (the robustness study's variations, a mode ramp during the cut included) reports no fault, with the fixed
and the adaptive kalman_acc; a stuck accelerometer degrades within the target (fixed and adaptive), a NaN burst on
the scale is bridged, left out and re-admitted, a drive current spike stays within 2x of kalman_current's nominal,
a late drive current is reported as a delay, a stuck scanner axis stops the run with everything up to the stop in
the bag. The full matrix, the noise-off targets, the whole variation study and the off-centre programs are in the
slow tier (test_fault_matrix.py).

The models are the cache's (identified first when it lacks them, as `hybridpos run` does)."""

from __future__ import annotations

import pytest

from compensator_node.strategy import StrategySettings
from hybridpos.config import load_config
from hybridpos.model_cache import ensure_models
from hybridpos.study.cases import Case
from hybridpos.study.faults import FaultCase, run_case
from hybridpos.study.robustness import Variation, cut_window_s, with_scenario

ACC = StrategySettings("kalman_acc")
# a representative subset of the robustness study's machines (hybridpos.study.robustness)
VARIED = (Variation("first_mode", -5), Variation("head_mass", 30), Variation("damping", -50), Variation("ramp", -3))


@pytest.fixture(scope="module")
def config():  # type: ignore[no-untyped-def]
    config = load_config()
    ensure_models(config, "kalman_acc")
    return config


@pytest.fixture(scope="module")
def nominal_um(config) -> float:  # type: ignore[no-untyped-def]
    row = run_case(None, ACC, config)
    assert (row.outcome, row.detected_as, row.exit_code) == ("completed", "", 0)
    return row.max_contour_um  # measured 8.5 µm


@pytest.mark.parametrize("strategy", ["kalman_acc", "kalman_acc_adaptive"])
@pytest.mark.parametrize("variation", VARIED, ids=lambda v: v.label)
def test_a_fault_free_run_on_a_varied_machine_reports_no_fault(config, variation: Variation,  # type: ignore[no-untyped-def]
                                                               strategy: str) -> None:
    ensure_models(config, strategy)
    machine = with_scenario(config, variation.scenario(config, cut_window_s(Case("robustness", "mousehole", "none"),
                                                                            config)))
    row = run_case(None, StrategySettings(strategy), machine)
    assert (row.outcome, row.reported) == ("completed", "")  # model mismatch is model health, not a fault


@pytest.mark.parametrize("strategy", ["kalman_acc", "kalman_acc_adaptive"])
def test_a_stuck_accelerometer_mid_notch_is_detected_within_20_ms_and_the_cut_finishes_degraded(  # type: ignore[no-untyped-def]
        config, nominal_um, strategy: str) -> None:
    ensure_models(config, strategy)
    row = run_case(FaultCase("accelerometer", "x", "stuck"), StrategySettings(strategy), config, nominal_um)
    assert (row.exit_code, row.outcome, row.run_complete, row.nothing_lost) == (0, "degraded", True, True)
    assert row.detected_as == "accelerometer x stuck" and row.latency_s <= 0.020  # measured 8 ms (both)
    assert row.max_contour_um <= 250.0  # required; measured 121 µm (both; stretch 50 µm not met)


def test_a_nan_burst_on_the_scale_is_bridged_left_out_and_readmitted(config, nominal_um) -> None:  # type: ignore[no-untyped-def]
    row = run_case(FaultCase("linear_scale", "x", "nan", duration_s=0.02), ACC, config, nominal_um)
    assert (row.exit_code, row.outcome, row.detected_as, row.latency_s) == (0, "degraded", "linear_scale x nan", 0.0)
    assert row.max_contour_um <= 20.0  # stretch; measured 8.5 µm


SPOILING = (FaultCase("accelerometer", "x", "gain", 0.5), FaultCase("accelerometer", "x", "delay", 0.005),
            FaultCase("linear_scale", "x", "drift", 0.005))


@pytest.mark.parametrize("case", SPOILING, ids=lambda c: c.label)
def test_a_gain_a_delay_and_a_drift_that_spoil_the_cut_are_reported_and_the_run_degrades(  # type: ignore[no-untyped-def]
        config, nominal_um, case: FaultCase) -> None:
    row = run_case(case, ACC, config, nominal_um)
    assert (row.exit_code, row.outcome, row.run_complete, row.nothing_lost) == (0, "degraded", True, True)
    assert row.detected_as.startswith(f"{case.signal} {case.axis} ") and "ERROR" in row.reported
    # measured (undetected before: 1061, 815, 293 µm): gain 121 µm after 0 ms, delay 513 µm after 71 ms,
    # drift 293 µm after 87 ms


CURRENT = StrategySettings("kalman_current")


@pytest.fixture(scope="module")
def current_nominal_um(config) -> float:  # type: ignore[no-untyped-def]
    ensure_models(config, "kalman_current")
    nominal = run_case(None, CURRENT, config)
    assert (nominal.outcome, nominal.reported) == ("completed", "")
    return nominal.max_contour_um  # measured 43.7 µm


def test_a_drive_current_spike_stays_within_twice_the_nominal_of_kalman_current(config, current_nominal_um) -> None:  # type: ignore[no-untyped-def]
    row = run_case(FaultCase("drive_current", "x", "spike", 50.0), CURRENT, config, current_nominal_um)
    assert (row.exit_code, row.run_complete, row.nothing_lost) == (0, True, True)
    assert row.max_contour_um <= 2.0 * current_nominal_um  # required


def test_a_late_drive_current_is_reported_as_a_delay_and_the_run_degrades(config, current_nominal_um) -> None:  # type: ignore[no-untyped-def]
    row = run_case(FaultCase("drive_current", "x", "delay", 0.005), CURRENT, config, current_nominal_um)
    assert (row.exit_code, row.outcome, row.run_complete, row.nothing_lost) == (0, "degraded", True, True)
    assert row.detected_as == "drive_current x delay" and row.latency_s <= 0.07  # measured 64 ms: the next jerk step
    assert row.max_contour_um <= 200.0  # measured 151 µm (444 µm unreported before the response test)


def test_a_stuck_scanner_axis_fails_the_run_with_every_cycle_up_to_the_stop_in_the_bag(config, nominal_um) -> None:  # type: ignore[no-untyped-def]
    row = run_case(FaultCase("scanner", "x", "stuck"), ACC, config, nominal_um)
    assert (row.exit_code, row.outcome, row.run_complete) == (1, "failed", False)
    assert row.nothing_lost and row.cycles_in_bag == row.cycles_expected == 551
    assert row.detected_as == "scanner x stuck" and row.latency_s == 0.001
    assert "scanner axis scan_x stuck" in row.message
