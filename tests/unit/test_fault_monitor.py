"""The fault monitor (compensator_node.fault_monitor) on its own: flat line on real plant readings (noise off, the
accelerometer quantised to 20 bits), standstill, non-finite bridging and re-admission, the innovation test, the
fade, the reduced-measurement gain, the y scale's jump test and the drive current's response test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compensator_node.fade import Fade
from compensator_node.fault_monitor import FaultMonitor
from compensator_node.kalman import SteadyStateEstimator, reduced_gain
from compensator_node.kalman_strategy import second_row_scales
from compensator_node.synthetic import two_mass_drive
from hybridpos.config import PROGRAM_DIR, load_config
from sim_node.plant import Plant
from trajectory_node.gcode import load_program
from trajectory_node.planner import plan_path
from trajectory_node.stream import setpoint_segment

NOISE_OFF = {"sensors": {"noise_enabled": False}}  # the accelerometer stays quantised (reference: 20 bits)
MID_NOTCH_S = 0.55


def _monitor(config, signal: str = "accelerometer") -> FaultMonitor:  # type: ignore[no-untyped-def]
    scales = second_row_scales(config, "acc" if signal == "accelerometer" else "current")
    return FaultMonitor(signal, scales, config.timing.control_period_s, max_hold_cycles=5)


def _mousehole_events(overrides: dict) -> list:  # type: ignore[type-arg]
    """The monitor's flat-line and non-finite tests on the plant following the mousehole's setpoints (axes get
    the path, as the Kalman strategies command), innovations neutral."""
    config = load_config(overrides=overrides)
    path = plan_path(load_program(PROGRAM_DIR / "mousehole.ngc", travel=config.travel), config.path_limits)
    plant, monitor = Plant(config), _monitor(config)
    out = plant.initial_output()
    for k in range(round(path.duration_s / 1e-3)):
        sp = setpoint_segment(path, k, config.timing.control_period_ns)
        for axis in range(3):
            monitor.check(axis, k * 1_000_000, (out.scale_position_m[axis], out.specific_force_m_s2[axis]), (0.0, 0.0),
                          (1.0, 1.0), sp.start.p[axis], sp.start.a[axis], abs(out.scale_velocity_m_s[axis]))
        out = plant.step(sp)
    return monitor.events


@pytest.mark.parametrize("overrides", [{}, NOISE_OFF], ids=["noise on", "noise off, quantised"])
def test_a_stuck_accelerometer_is_found_within_20_ms_mid_notch_and_a_healthy_one_never(overrides: dict) -> None:  # type: ignore[type-arg]
    assert _mousehole_events(overrides) == []
    stuck = {**overrides, "faults": [{"signal": "accelerometer", "axis": "x", "kind": "stuck", "start_s": MID_NOTCH_S}]}
    (event,) = _mousehole_events(stuck)
    assert (event.signal, event.axis, event.kind, event.level, event.test) == ("accelerometer", "x", "stuck", 2,
                                                                                "flat line")
    assert 0 < event.stamp_ns * 1e-9 - MID_NOTCH_S <= 0.020  # measured: 8 ms
    assert event.onset_cycles >= 5


def test_ten_seconds_at_standstill_raise_no_alarm_with_noise_off_and_a_quantised_accelerometer() -> None:
    config = load_config(overrides=NOISE_OFF)
    plant, monitor = Plant(config), _monitor(config)
    out = plant.initial_output()
    rest = setpoint_segment(plan_path(load_program(PROGRAM_DIR / "mousehole.ngc", travel=config.travel),
                                      config.path_limits), 0, config.timing.control_period_ns)
    readings = set()
    for k in range(10_000):
        for axis in range(3):
            monitor.check(axis, k * 1_000_000, (out.scale_position_m[axis], out.specific_force_m_s2[axis]), (0.0, 0.0),
                          (1.0, 1.0), 0.0, 0.0, abs(out.scale_velocity_m_s[axis]))
        readings.add(float(out.specific_force_m_s2[2]))
        out = plant.step(type(rest)(k * 1_000_000, 1e-3, rest.start, rest.start))
    assert monitor.events == [] and len(readings) <= 2  # the quantised reading repeats exactly: no alarm for that


def test_a_non_finite_reading_is_bridged_then_left_out_then_readmitted() -> None:
    config = load_config()
    monitor = _monitor(config)
    used = []
    for k in range(40):
        acc = math.nan if 3 <= k < 12 else 0.0
        used.append(monitor.check(0, k, (0.0, acc), (0.0, 0.0), (1.0, 1.0), 0.0, 0.0, 0.0))
    assert used[:3] == [(0, 1)] * 3 and used[3:12] == [(0,)] * 9
    assert used[12:31] == [(0,)] * 19 and used[31:] == [(0, 1)] * 9  # finite for readmit_cycles = 20 cycles
    assert [(e.stamp_ns, e.kind, e.level) for e in monitor.events] == [(3, "nan", 1), (8, "nan", 2), (31, None, 0)]


def test_an_isolated_outlier_is_left_out_and_a_persistent_offset_excludes_the_row() -> None:
    monitor = _monitor(load_config())
    rng = np.random.default_rng(1)
    checks = [monitor.check(1, k, (0.0, 0.0), (float(rng.normal()) * 1e-3, float(rng.normal())), (1e-6, 1.0), 0.0, 0.0,
                            0.0) for k in range(200)]
    assert set(checks) == {(0, 1)} and monitor.events == []  # consistent innovations: nothing
    big = 60.0 * monitor.settings.allowance_accelerometer[1]  # beyond the χ² bound with the model-error allowance
    assert monitor.check(1, 200, (0.0, 0.0), (0.0, big), (1e-6, 1.0), 0.0, 0.0, 0.0) == (0,)
    assert monitor.check(1, 201, (0.0, 0.0), (0.0, 0.1), (1e-6, 1.0), 0.0, 0.0, 0.0) == (0, 1)
    assert [(e.kind, e.level) for e in monitor.events] == [("outlier", 1)]
    offset = 4.0 * monitor.settings.allowance_accelerometer[1]  # each sample below the χ²(1) bound, 4 above χ²(5)'s
    rows = [monitor.check(1, 202 + k, (0.0, 0.0), (0.0, offset), (1e-6, 1.0), 0.0, 0.0, 0.0) for k in range(6)]
    assert rows[-1] == (0,) and monitor.excluded(1) == (False, True)
    assert [(e.kind, e.level, e.test) for e in monitor.events[1:]] == [("inconsistent", 2, "innovation")]


def test_the_fade_removes_the_step_of_a_new_source_within_20_ms_without_a_step() -> None:
    fade = Fade(1e-3)
    assert fade.cycles == 20
    out = [fade.apply(np.array([1.0, 1.0, 1.0]), False)]
    for k in range(25):
        out.append(fade.apply(np.array([0.0, 0.0, 0.0]), k == 0))  # the new estimate is 1 lower
    starts = np.array([o[0] for o in out])
    assert starts[1] == pytest.approx(1.0) and starts[21:].max() == 0.0
    assert np.abs(np.diff(starts)).max() <= math.pi / 2 / 20 * 1.01  # raised cosine: at most π/(2N) per cycle


def test_the_reduced_gain_updates_only_with_the_kept_row_and_freezes_what_only_the_other_row_sees() -> None:
    from compensator_node.kalman import NoiseModel, augment

    s = two_mass_drive()
    system = augment(s.model, ("lin", "acc"), "tcp", s.disturbance_b, NoiseModel((1e-8, 1e-3), 1e-2, 1.0, 1e-4),
                     s.disturbance_d, "acc")
    full = SteadyStateEstimator(system)
    scale_only = reduced_gain(system, (0,))
    assert np.all(scale_only[:, 1] == 0.0) and scale_only[-1, 0] == 0.0  # β is the accelerometer's: frozen
    assert np.all(scale_only[:-1, 0] != 0.0)  # the model states and the force (it acts through F) are updated
    z0 = full.state
    full.step(np.array([1e-6, math.nan]), np.zeros(1), (0,))
    expected = system.F @ (z0 + scale_only @ (np.array([1e-6, 0.0]) - system.H @ z0))
    np.testing.assert_allclose(full.state, expected, rtol=1e-12, atol=1e-18)


def test_the_low_band_test_excludes_a_reading_that_leaves_the_commanded_motion_and_keeps_one_that_follows() -> None:
    config = load_config()
    monitor = _monitor(config)
    bound = monitor.settings.band_margin * monitor.settings.band_accelerometer_m_s2[0]
    rng = np.random.default_rng(2)

    def check(k: int, unexplained: float) -> tuple[int, ...]:
        return monitor.check(0, k, (0.0, unexplained), (0.0, 0.0), (1.0, 1.0), 0.0, 0.0, 0.0,
                             (0.0, unexplained))

    assert all(check(k, 0.8 * bound * float(np.sin(0.3 * k)) + 1e-3 * float(rng.normal())) == (0, 1)
               for k in range(500))  # an oscillation near the structure's modes: the low band hardly sees it
    assert [check(k, 0.4 * bound) for k in range(500, 1000)][-1] == (0, 1) and monitor.events == []  # below it
    rows = [check(k, 1.2 * bound) for k in range(1000, 1200)]
    (event,) = monitor.events
    assert (event.signal, event.kind, event.level, event.test) == ("accelerometer", "inconsistent", 2, "low band")
    assert rows[-1] == (0,) and monitor.excluded(0) == (False, True)
    assert 0 < event.onset_cycles < 100  # its rise above half the bound


@pytest.mark.parametrize(("late_cycles", "jerk_m_s3", "detected"), [(0, 2000.0, False), (2, 2000.0, True),
                                                                    (2, 200.0, False)],
                         ids=["on time", "2 ms late", "2 ms late, a rapid's jerk: not tested"])
def test_the_response_test_finds_a_drive_current_that_answers_the_command_late(late_cycles: int, jerk_m_s3: float,
                                                                                 detected: bool) -> None:
    """A current that follows g a* in the same cycle passes; one late by two cycles is a delay at the first step
    of the commanded jerk (a* ramps to ±5 m/s² and back); a rapid's jerk steps are too small to tell."""
    config = load_config()
    monitor = _monitor(config, "drive_current")
    g = second_row_scales(config, "current")[0][0]
    rng = np.random.default_rng(3)
    step = jerk_m_s3 * 1e-3  # Δa* per cycle
    steps = np.repeat(step * np.array([1, 0, -1, -1, 0, 1]), round(5.0 / step))  # ramps of 5 m/s², holds
    a = np.concatenate([np.zeros(50), np.cumsum(np.tile(steps, 3))])
    current = g * np.concatenate([np.zeros(late_cycles), a])[: len(a)] + 0.05 * rng.normal(size=len(a))
    for k, (a_k, i_k) in enumerate(zip(a, current)):
        monitor.check(0, k * 1_000_000, (0.0, float(i_k)), (0.0, 0.0), (1.0, 1.0), 0.0, float(a_k), 0.0)
    assert [(e.signal, e.kind, e.level, e.test) for e in monitor.events] == (
        [("drive_current", "delay", 2, "response")] if detected else [])
    if detected:
        assert monitor.events[0].stamp_ns <= 52 * 1_000_000  # at the first step of the jerk


def test_the_jump_test_bridges_a_spike_and_excludes_a_step_of_the_y_scale_and_leaves_x_to_the_other_tests() -> None:
    """y: a 50 µm spike is one outlier left out, a 50 µm step that stays a second one in a row; x has no jump test
    (off the bridge centre its fault-free Δ² is 4.4 × the centre's)."""
    config = load_config()

    def run(axis: int, offsets: dict[int, float]) -> list[tuple[str, int, str]]:
        monitor = _monitor(config)
        for k in range(300):
            error = 2e-6 * math.sin(0.01 * k) + offsets.get(k, offsets.get(-1, 0.0) if k > 200 else 0.0)
            monitor.check(axis, k, (error, 0.0), (0.0, 0.0), (1.0, 1.0), 0.0, 0.0, 0.0, (error, 0.0))
        return [(e.kind or "", e.level, e.test) for e in monitor.events]

    assert run(1, {200: 50e-6}) == [("outlier", 1, "jump")]
    assert run(1, {-1: 50e-6}) == [("outlier", 1, "jump"), ("inconsistent", 2, "jump")]
    assert run(0, {200: 50e-6}) == run(0, {-1: 50e-6}) == []
