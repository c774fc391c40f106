"""Sensor timing: identification of delay and bandwidth, lag compensation, timing files."""

import math

import numpy as np
import pytest

from compensator_node.sensor_timing import (
    LagCorrector,
    SensorTiming,
    fit_sensor_timing,
    lag_advance_weights,
    load_timings,
    save_timings,
    sensor_response,
)
from hybridpos.errors import BadInputError

T = 1e-3


def test_lag_advance_weights_extrapolate_quadratics_exactly():
    t = np.arange(3) * -T  # samples k, k−1, k−2
    c = lag_advance_weights(37e-6, T)

    def signal(x):
        return 0.3 - 2.0 * x + 5e3 * x * x
    assert c @ signal(t) == pytest.approx(signal(37e-6), abs=1e-12)
    np.testing.assert_allclose(lag_advance_weights(0.0, T), [1.0, 0.0, 0.0], atol=0)


def test_lag_corrector_removes_a_50_us_delay_of_a_30_hz_signal():
    w = 2 * math.pi * 30.0
    t = np.arange(200) * T
    delayed = np.sin(w * (t - 50e-6))
    corrector = LagCorrector(np.array([50e-6, 0.0, -50e-6]), T)
    out = np.array([corrector.step(np.array([d, d, d])) for d in delayed])
    assert np.abs(out[10:, 0] - np.sin(w * t[10:])).max() < 2e-4  # uncorrected: 9.4e-3
    np.testing.assert_array_equal(out[:, 1], delayed)
    assert np.abs(out[10:, 2] - np.sin(w * (t[10:] - 100e-6))).max() < 2e-4


def test_fit_recovers_the_delay_and_bandwidth_of_a_first_order_sensor():
    rng = np.random.default_rng(7)
    dt = 1e-4
    fine_t = np.arange(20000) * dt
    steps = np.repeat(rng.choice([-1.0, 1.0], 200), 100)  # 10 ms random steps, smoothed over 3 ms
    reference = 5.0 * np.convolve(steps, np.ones(30) / 30, mode="same")
    sample_t = fine_t[::10][5:]
    measured = 0.98 * sensor_response(fine_t, reference, sample_t, 100e-6, 1000.0) + 0.02
    measured += 0.005 * rng.standard_normal(len(sample_t))
    fit = fit_sensor_timing(fine_t, reference, sample_t, measured)
    assert fit.lag_s == pytest.approx(100e-6 + 1 / (2 * math.pi * 1000.0), abs=2e-6)
    assert fit.delay_s == pytest.approx(100e-6, abs=15e-6)
    assert fit.bandwidth_hz == pytest.approx(1000.0, rel=0.15)
    assert fit.gain == pytest.approx(0.98, abs=2e-3)


def test_timing_files_round_trip_and_refuse_another_signal(tmp_path):
    timings = {"x": SensorTiming(1e-4, 1000.0, 1.0, 0.01), "y": SensorTiming(2e-4, 800.0, 0.9, 0.02)}
    path = save_timings(tmp_path / "t.yaml", "acc", timings)
    assert load_timings(path, "acc") == timings
    with pytest.raises(BadInputError, match="signal 'current'"):
        load_timings(path, "current")
    with pytest.raises(BadInputError, match="not found"):
        load_timings(tmp_path / "missing.yaml", "acc")


@pytest.mark.slow
def test_the_plant_accelerometer_lag_is_identified_within_3_us():
    """Reference plant: 1 kHz first-order low-pass and one physics step of transport delay, λ ≈ 259 µs; a
    bandwidth changed to add 50 µs of lag is seen as +50 µs."""
    from hybridpos.bench.accuracy_scheduled import mismatched_bandwidth_hz
    from hybridpos.config import load_config
    from hybridpos.identification import identify_sensor_timing
    from sim_node.plant import Plant

    config = load_config()
    expected = config.timing.physics_period_s + 1 / (2 * math.pi * config.sensors.accelerometer_bandwidth_hz)
    nominal = identify_sensor_timing(Plant(config), config, 2, "acc")
    assert nominal.lag_s == pytest.approx(expected, abs=3e-6)
    slower = load_config(overrides={"sensors": {"accelerometer_bandwidth_hz": mismatched_bandwidth_hz(config)}})
    assert identify_sensor_timing(Plant(slower), slower, 2, "acc").lag_s - nominal.lag_s == pytest.approx(
        50e-6, abs=2e-6)


def test_the_lag_correction_is_the_difference_to_the_models_timing(tmp_path):
    from compensator_node.model_store import schedule_timing_path
    from compensator_node.scheduled import lag_correction_s
    from hybridpos.config import load_config

    config = load_config()
    made = {a: SensorTiming(1e-4, 1000.0, 1.0, 0.0) for a in "xyz"}
    save_timings(schedule_timing_path(tmp_path, "acc"), "acc", made)
    now = save_timings(tmp_path / "now.yaml", "acc", {"x": SensorTiming(1.5e-4, 1000.0, 1.0, 0.0),
                                                     "z": SensorTiming(1e-4, 2000.0, 1.0, 0.0)})
    delta = lag_correction_s(config, "acc", tmp_path, now)
    expected_z = 1 / (2 * math.pi * 2000.0) - 1 / (2 * math.pi * 1000.0)
    np.testing.assert_allclose(delta, [50e-6, 0.0, expected_z], rtol=0, atol=1e-15)
