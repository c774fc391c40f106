"""Injected faults (DESIGN §10): what each kind does to a reading, that the plant never sees them, the stuck
scanner axis."""

from __future__ import annotations

import numpy as np
import pytest

from hybridpos.config import load_config
from hybridpos.errors import RunFailed
from hybridpos.pva import Pva, PvaSegment
from scanner_node.scanner import STUCK_TOLERANCE_M, Scanner, ScannerFault
from sim_node.faults import SensorFaults, SensorReadings
from sim_node.plant import Plant

T_NS = 1_000_000
START_S = 0.005  # cycle 5


def _faults(**entry: object) -> SensorFaults:
    config = load_config(overrides={"faults": [{"axis": "y", "start_s": START_S, **entry}]})
    return SensorFaults(config.faults, T_NS)


def _series(faults: SensorFaults, cycles: int = 12) -> list[SensorReadings]:
    """Readings 1000 + k (position), 10 + k (velocity), 100 + k (acceleration), 20 + k (current) at cycle k, the
    faults applied."""
    out = []
    for k in range(cycles):
        r = SensorReadings(np.full(3, 1000.0 + k), np.full(3, 10.0 + k), np.full(3, 100.0 + k), np.full(3, 20.0 + k))
        out.append(faults.apply(k * T_NS, r))
    return out


def _column(series: list[SensorReadings], field: str) -> list[float]:
    return [float(getattr(r, field)[1]) for r in series]


def test_each_kind_changes_the_reading_from_its_start_as_designed() -> None:
    k = np.arange(12)
    before, after = k < 5, k >= 5
    acc = {kind: np.array(_column(_series(_faults(signal="accelerometer", kind=kind, **extra)), "specific_force_m_s2"))
           for kind, extra in (("stuck", {}), ("bias", {"value": 0.5}), ("drift", {"value": 2.0}),
                               ("spike", {"value": 7.0}), ("gain", {"value": 0.1}), ("delay", {"value": 0.003}))}
    clean = 100.0 + k
    for kind, values in acc.items():
        np.testing.assert_array_equal(values[before], clean[before], err_msg=kind)
    np.testing.assert_array_equal(acc["stuck"][after], 105.0)
    np.testing.assert_array_equal(acc["bias"][after], clean[after] + 0.5)
    np.testing.assert_allclose(acc["drift"][after], clean[after] + 2.0 * (k[after] - 5) * 1e-3, rtol=1e-15)
    np.testing.assert_array_equal(acc["spike"], np.where(k == 5, clean + 7.0, clean))
    np.testing.assert_allclose(acc["gain"][after], 1.1 * clean[after], rtol=1e-15)
    np.testing.assert_array_equal(acc["delay"][after], clean[after] - 3.0)


def test_a_delay_before_enough_history_reports_the_first_reading() -> None:
    early = load_config(overrides={"faults": [{"signal": "drive_current", "axis": "x", "kind": "delay",
                                               "value": 0.004, "start_s": 0.001}]})
    series = _series(SensorFaults(early.faults, T_NS), 8)
    assert [float(r.drive_current_a[0]) for r in series] == [20, 20, 20, 20, 20, 21, 22, 23]


def test_a_nan_lasts_its_duration_and_takes_the_scale_velocity_along() -> None:
    series = _series(_faults(signal="linear_scale", kind="nan", duration_s=0.003))
    pos, vel = _column(series, "scale_position_m"), _column(series, "scale_velocity_m_s")
    assert [np.isnan(p) for p in pos] == [False] * 5 + [True] * 3 + [False] * 4
    assert [np.isnan(v) for v in vel] == [np.isnan(p) for p in pos]
    assert float(series[7].scale_position_m[0]) == 1007.0  # other axes untouched


def test_the_scale_velocity_follows_its_position_as_a_derivative() -> None:
    stuck = _series(_faults(signal="linear_scale", kind="stuck"))
    assert _column(stuck, "scale_position_m")[5:] == [1005.0] * 7
    assert _column(stuck, "scale_velocity_m_s")[5:] == [0.0] * 7
    drift = _series(_faults(signal="linear_scale", kind="drift", value=0.01))
    assert _column(drift, "scale_velocity_m_s")[6] == pytest.approx(16.01)
    bias = _series(_faults(signal="linear_scale", kind="bias", value=0.01))
    assert _column(bias, "scale_velocity_m_s") == [10.0 + k for k in range(12)]


def test_faults_change_what_the_sensors_report_never_the_plant() -> None:
    faulty = load_config(overrides={"faults": [
        {"signal": "accelerometer", "axis": "x", "kind": "stuck", "start_s": 0.002},
        {"signal": "linear_scale", "axis": "y", "kind": "bias", "value": 1e-3, "start_s": 0.0}]})
    runs = []
    for config in (load_config(), faulty):
        plant = Plant(config)
        outs = [plant.initial_output()]
        for k in range(30):
            p = np.array([1e-4 * k * k, 0.0, 0.0]) * 1e-3
            outs.append(plant.step(PvaSegment(k * T_NS, 1e-3, Pva(p, np.zeros(3), np.zeros(3)),
                                              Pva(p, np.zeros(3), np.zeros(3)))))
        runs.append(outs)
    for clean, fault in zip(*runs):
        np.testing.assert_array_equal(clean.tcp_true_m, fault.tcp_true_m)
        np.testing.assert_array_equal(clean.drive_current_a, fault.drive_current_a)
        np.testing.assert_array_equal(clean.scale_position_m[[0, 2]], fault.scale_position_m[[0, 2]])
        np.testing.assert_array_equal(clean.scale_position_m[1] + 1e-3, fault.scale_position_m[1])
    held = [o.specific_force_m_s2[0] for o in runs[1][2:]]
    assert len(set(held)) == 1 and len({o.specific_force_m_s2[0] for o in runs[0][2:]}) > 1


def _scanner_step(scanner: Scanner, k: int, p_m: float) -> object:
    command = PvaSegment(k * T_NS, 1e-3, Pva(np.array([p_m, 0, 0]), np.zeros(3), np.zeros(3)),
                         Pva(np.array([p_m + 1e-4, 0, 0]), np.zeros(3), np.zeros(3)))
    return scanner.step(command, 1e-4 * (np.arange(1, 11) - 10), np.zeros((10, 3)))


def test_a_stuck_scanner_axis_stays_where_it_is_and_stops_the_run_naming_axis_and_stamp() -> None:
    config = load_config(overrides={"faults": [{"signal": "scanner", "axis": "x", "kind": "stuck", "start_s": 0.0035}]})
    scanner = Scanner(config)
    for k in range(3):
        _scanner_step(scanner, k, 1e-4 * k)
    with pytest.raises(ScannerFault, match=r"scanner axis scan_x stuck at 0\.3500 mm: it should be at 0\.3683 mm at "
                                           r"3600000 ns \(cycle stamped 4000000 ns\); controlled stop") as caught:
        _scanner_step(scanner, 3, 3e-4)
    assert (caught.value.axis, caught.value.kind, caught.value.stamp_ns) == ("x", "stuck", 4_000_000)


def test_a_stuck_scanner_axis_asked_to_stay_within_the_tolerance_is_no_fault_and_one_step_beyond_is() -> None:
    """The head's position-error monitor sees a stuck axis only once the command leaves where it stuck: kalman_acc's
    scanner z moves 0.09 µm after mid-notch on the mousehole, so its stuck z is no fault and costs nothing."""
    config = load_config(overrides={"faults": [{"signal": "scanner", "axis": "z", "kind": "stuck", "start_s": 0.0015}]})

    def step(scanner: Scanner, k: int, z_m: float) -> object:
        command = PvaSegment(k * T_NS, 1e-3, Pva(np.array([0, 0, z_m]), np.zeros(3), np.zeros(3)),
                             Pva(np.array([0, 0, z_m]), np.zeros(3), np.zeros(3)))
        return scanner.step(command, 1e-4 * (np.arange(1, 11) - 10), np.zeros((10, 3)))

    scanner = Scanner(config)
    for k in range(6):
        step(scanner, k, 0.9 * STUCK_TOLERANCE_M * min(k, 3) / 3)
    with pytest.raises(ScannerFault, match="scanner axis scan_z stuck"):
        step(scanner, 6, 2.0 * STUCK_TOLERANCE_M)


def test_a_non_finite_scanner_command_is_a_controlled_stop() -> None:
    scanner = Scanner(load_config())
    with pytest.raises(RunFailed, match="/scanner/command stamped 0 ns is not finite"):
        _scanner_step(scanner, 0, float("nan"))
