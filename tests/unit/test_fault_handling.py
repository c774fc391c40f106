"""Faults through kalman_acc on the batch engine (issue 13), the representative cases of CI: a fault-free run on
the nominal and on varied machines reports no fault, a stuck accelerometer degrades within the target, a NaN burst
on the scale is bridged, left out and re-admitted, a stuck scanner axis stops the run with everything up to the stop
in the bag. The full matrix and the kalman_current targets are in the slow tier (test_fault_matrix.py).

The models are the cache's (identified first when it lacks them, as `hybridpos run` does)."""

from __future__ import annotations

import pytest

from compensator_node.strategy import StrategySettings
from hybridpos.config import load_config
from hybridpos.model_cache import ensure_models
from hybridpos.study.faults import FaultCase, run_case

ACC = StrategySettings("kalman_acc")
VARIED = {  # a representative subset of the issue-12 variation study (first mode −5 %, Z slide +30 %, damping −50 %)
    "first mode -5 %": {"plant_actual": {"bridge": {"horizontal": {"frequency_hz": 22.152},
                                                    "vertical": {"frequency_hz": 33.228}}}},
    "Z slide mass +30 %": {"plant_actual": {"z_slide": {"mass_kg": 65.0}}},
    "bridge damping -50 %": {"plant_actual": {"bridge": {"horizontal": {"damping_n_s_m": 1250.0},
                                                         "vertical": {"damping_n_s_m": 1250.0}}}},
}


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


@pytest.mark.parametrize("variation", VARIED)
def test_a_fault_free_run_on_a_varied_machine_reports_no_fault(config, variation: str) -> None:  # type: ignore[no-untyped-def]
    row = run_case(None, ACC, load_config(overrides=VARIED[variation]))
    assert (row.outcome, row.detected_as) == ("completed", "")  # model mismatch is model health, not a fault


def test_a_stuck_accelerometer_mid_notch_is_detected_within_20_ms_and_the_cut_finishes_degraded(config,  # type: ignore[no-untyped-def]
                                                                                              nominal_um) -> None:
    row = run_case(FaultCase("accelerometer", "x", "stuck"), ACC, config, nominal_um)
    assert (row.exit_code, row.outcome, row.run_complete, row.nothing_lost) == (0, "degraded", True, True)
    assert row.detected_as == "accelerometer x stuck" and row.latency_s <= 0.020  # measured 5 ms
    assert row.max_contour_um <= 250.0  # required; measured 121 µm (stretch 50 µm not met)


def test_a_nan_burst_on_the_scale_is_bridged_left_out_and_readmitted(config, nominal_um) -> None:  # type: ignore[no-untyped-def]
    row = run_case(FaultCase("linear_scale", "x", "nan", duration_s=0.02), ACC, config, nominal_um)
    assert (row.exit_code, row.outcome, row.detected_as, row.latency_s) == (0, "degraded", "linear_scale x nan", 0.0)
    assert row.max_contour_um <= 20.0  # stretch; measured 8.5 µm


def test_a_stuck_scanner_axis_fails_the_run_with_every_cycle_up_to_the_stop_in_the_bag(config, nominal_um) -> None:  # type: ignore[no-untyped-def]
    row = run_case(FaultCase("scanner", "x", "stuck"), ACC, config, nominal_um)
    assert (row.exit_code, row.outcome, row.run_complete) == (1, "failed", False)
    assert row.nothing_lost and row.cycles_in_bag == row.cycles_expected == 551
    assert row.detected_as == "scanner x stuck" and row.latency_s == 0.001
    assert "scanner axis scan_x stuck" in row.message
