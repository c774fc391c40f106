"""Slow tier of issue 13: the full fault matrix, the targets with noise on and off, and no fault on any fault-free
run of the variation study (models from the cache, identified first when it lacks them)."""

from __future__ import annotations

import pytest

from compensator_node.strategy import StrategySettings
from hybridpos.bench.accuracy_faults import accuracy_rows_faults, fault_matrix_rows
from hybridpos.config import load_config
from hybridpos.model_cache import ensure_models
from hybridpos.study.faults import run_case

UNUSED = {"kalman_acc": "drive_current", "kalman_current": "accelerometer"}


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
        signal, axis, kind = r["case"].split()[:3]
        if signal == UNUSED[r["strategy"]]:  # the strategy does not read it: nothing changes
            assert (r["outcome"], r["detected_as"], r["max_contour_um"]) == ("completed", "", r["nominal_um"]), label
        if signal == "scanner" and axis in "xy":
            assert r["outcome"] == "failed" and r["latency_ms"] <= 20.0, label
        if kind == "nan" and signal != UNUSED[r["strategy"]]:
            assert r["detected_as"] == f"{signal} {axis} nan" and r["latency_ms"] == 0.0, label


@pytest.mark.slow
def test_the_fault_targets_hold_with_noise_on_and_off() -> None:
    rows = accuracy_rows_faults()
    failed = [(r["case"], r["sensors"], r["ours_um"], r["latency_ms"], r["outcome"]) for r in rows
              if not r["met_required"]]
    assert failed == []


def _variations() -> dict[str, dict]:  # type: ignore[type-arg]
    plant = load_config().plant
    h, v = plant.bridge.horizontal, plant.bridge.vertical
    friction = plant.friction.x

    def modes(**scale: float) -> dict:  # type: ignore[type-arg]
        return {"plant_actual": {"bridge": {
            "horizontal": {"frequency_hz": h.frequency_hz * scale.get("f", 1.0),
                           "damping_n_s_m": h.damping_n_s_m * scale.get("c", 1.0)},
            "vertical": {"frequency_hz": v.frequency_hz * scale.get("f", 1.0),
                         "damping_n_s_m": v.damping_n_s_m * scale.get("c", 1.0)}}}}

    def friction_scaled(s: float) -> dict:  # type: ignore[type-arg]
        axis = {"static_n": friction.static_n * s, "kinetic_n": friction.kinetic_n * s,
                "viscous_n_s_m": friction.viscous_n_s_m * s}
        return {"plant_actual": {"friction": {a: axis for a in "xyz"}}}

    return {"nominal": {}, "noise off": {"sensors": {"noise_enabled": False}}, "first mode -5 %": modes(f=0.95),
            "first mode +5 %": modes(f=1.05), "Z slide +30 %": {"plant_actual": {"z_slide": {
                "mass_kg": plant.z_slide.mass_kg * 1.3}}}, "damping -50 %": modes(c=0.5),
            "damping +50 %": modes(c=1.5), "friction -30 %": friction_scaled(0.7),
            "friction +30 %": friction_scaled(1.3)}


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["kalman_acc", "kalman_current"])
def test_no_fault_is_reported_on_any_fault_free_run_of_the_variation_study(strategy: str) -> None:
    """Model mismatch is model health, never a fault. (The −3 % frequency ramp needs plant_drift in the plant,
    which does not act yet: not in this study.)"""
    reported = []
    for name, overrides in _variations().items():
        config = load_config(overrides=overrides or None)
        ensure_models(config, strategy)
        for program in ("mousehole.ngc", "corner_r2.ngc", "corner_r18_f50.ngc"):
            row = run_case(None, StrategySettings(strategy), config, program_name=program)
            if row.detected_as or row.outcome != "completed":
                reported.append((name, program, row.detected_as, row.outcome))
    assert reported == []
