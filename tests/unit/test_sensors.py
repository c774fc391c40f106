"""Sensors: seeded (same seed -> bit-identical streams), noise statistics as configured, bias and gravity."""

import math

import numpy as np
from scipy import signal

from hybridpos.config import load_config
from hybridpos.pva import Pva, PvaSegment
from sim_node.plant import Plant, PlantOutput


def _motion(k: int) -> Pva:
    t, w = k * 1e-3, 2 * math.pi * 4.0
    amplitude = np.array([0.004, 0.003, 0.0005])
    return Pva(amplitude * np.sin(w * t), amplitude * w * np.cos(w * t), -amplitude * w * w * np.sin(w * t))


def _run(config_overrides: dict, cycles: int, moving: bool = True) -> list[PlantOutput]:
    plant = Plant(load_config(overrides=config_overrides))
    rest = Pva.rest(np.zeros(3))
    outs = [plant.initial_output()]
    for k in range(cycles):
        start, end = (_motion(k), _motion(k + 1)) if moving else (rest, rest)
        outs.append(plant.step(PvaSegment(k * 1_000_000, 1e-3, start, end)))
    return outs


def _stream(outs: list[PlantOutput]) -> np.ndarray:
    return np.array(
        [
            np.concatenate(
                [
                    o.scale_position_m,
                    o.scale_velocity_m_s,
                    o.specific_force_m_s2,
                    o.drive_current_a,
                    o.tcp_true_m.ravel(),
                ]
            )
            for o in outs
        ]
    )


def test_same_seed_gives_bit_identical_sensor_streams() -> None:
    a, b = _stream(_run({}, 200)), _stream(_run({}, 200))
    assert np.array_equal(a, b)
    c = _stream(_run({"sensors": {"seed": 7}}, 200))
    assert not np.array_equal(a[:, :12], c[:, :12])
    np.testing.assert_array_equal(a[:, 12:], c[:, 12:])  # the noise does not reach the physics (tcp_true)


def test_noise_statistics_match_the_configuration() -> None:
    overrides = {"sensors": {"scale_resolution_m": 0.0, "current_resolution_a": 0.0,
                             "accelerometer_resolution_m_s2": 0.0}}
    config = load_config(overrides=overrides)
    s, fs = config.sensors, 1.0 / config.timing.control_period_s
    noisy = _stream(_run(overrides, 4000, moving=False))[100:]
    clean = _stream(
        _run({**overrides, "sensors": {**overrides["sensors"], "noise_enabled": False}}, 4000, moving=False)
    )[100:]
    noise = noisy - clean
    acc_std = s.accelerometer_noise_density_m_s2_rthz * math.sqrt(fs / 2)
    np.testing.assert_allclose(noise[:, 0:3].std(axis=0), s.scale_noise_std_m, rtol=0.1)
    np.testing.assert_allclose(noise[:, 6:9].std(axis=0), acc_std, rtol=0.1)
    np.testing.assert_allclose(noise[:, 9:12].std(axis=0), s.current_noise_std_a, rtol=0.1)
    _, psd = signal.welch(noise[:, 6:9], fs=fs, nperseg=256, axis=0)  # one-sided, (m/s²)²/Hz
    np.testing.assert_allclose(
        np.sqrt(psd[1:-1].mean(axis=0)), s.accelerometer_noise_density_m_s2_rthz, rtol=0.1
    )
    assert np.abs(noise[:, 3:6]).max() == 0.0  # scale velocity carries no noise


def test_accelerometer_reads_gravity_and_bias_at_rest() -> None:
    config = load_config()
    out = _run({"sensors": {"noise_enabled": False}}, 20, moving=False)[-1]
    expected = np.array(config.sensors.accelerometer_bias_m_s2) + np.array([0.0, 0.0, 9.81])
    np.testing.assert_allclose(out.specific_force_m_s2, expected, atol=config.sensors.accelerometer_resolution_m_s2 / 2)


def test_scale_accelerometer_and_current_are_quantised_to_their_resolution() -> None:
    config = load_config()
    for out in _run({}, 50)[1:]:
        for values, step in (
            (out.scale_position_m, config.sensors.scale_resolution_m),
            (out.specific_force_m_s2, config.sensors.accelerometer_resolution_m_s2),
            (out.drive_current_a, config.sensors.current_resolution_a),
        ):
            np.testing.assert_allclose(values / step, np.round(values / step), atol=1e-6)


def test_accelerometer_follows_the_head_acceleration_within_its_bandwidth() -> None:
    """Rigid machine without friction, 4 Hz motion: specific force = −A ω² sin(ωt) + g to < 5 % of A ω².

    (On the flexible machine the head also carries the structure's vibration, e.g. the Z friction reversing
    on the vertical bridge mode, so there the reference would be the structure's own motion.)"""
    no_friction = {"static_n": 0.0, "kinetic_n": 0.0, "viscous_n_s_m": 0.0}
    outs = _run(
        {
            "plant": {"structure": "rigid", "friction": {a: no_friction for a in "xyz"}},
            "sensors": {"noise_enabled": False, "accelerometer_bias_m_s2": [0.0, 0.0, 0.0],
                        "accelerometer_resolution_m_s2": 0.0},
        },
        500,
    )
    measured = np.array([o.specific_force_m_s2 for o in outs[250:]])
    expected = np.array([_motion(k).a for k in range(250, 501)]) + np.array([0.0, 0.0, 9.81])
    amplitude = np.array([0.004, 0.003, 0.0005]) * (2 * math.pi * 4.0) ** 2
    assert (np.abs(measured - expected).max(axis=0) < 0.05 * amplitude).all()
