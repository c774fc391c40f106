"""The dynamic scanner: second-order galvo response plus transport delay, field-limited, saturation timed."""

from collections.abc import Callable

import numpy as np
import pytest

from hybridpos.config import load_config
from hybridpos.pva import Pva, PvaSegment
from scanner_node.galvo import GalvoDynamics
from scanner_node.scanner import Scanner

T_S = 1e-3
FINE_S = -1e-4 * np.arange(9, -1, -1)  # the plant's fine times relative to t_k


def dynamic_config(**scanner: object):
    return load_config(overrides={"scanner": {"mode": "dynamic", **scanner}})


def segments(path: Callable[[float], Pva], n: int) -> list[PvaSegment]:
    return [PvaSegment(k * 1_000_000, T_S, path(k * T_S), path((k + 1) * T_S)) for k in range(n)]


def run(scanner: Scanner, commands: list[PvaSegment]) -> tuple[np.ndarray, np.ndarray]:
    """Absolute fine times and deflections (tcp_true = 0) for cycles 1 … n (command of cycle k−1)."""
    times, deflection = [], []
    for k, command in enumerate(commands, start=1):
        out = scanner.step(command, FINE_S, np.zeros((10, 3)))
        times.append(k * T_S + FINE_S)
        deflection.append(out.tcp_actual_m)
    return np.concatenate(times), np.concatenate(deflection)


def test_unit_step_response_matches_the_closed_form() -> None:
    f_hz, zeta, h = 800.0, 0.7, 1e-5
    galvo = GalvoDynamics([f_hz], [zeta], h, 100)
    x = galvo.advance(np.ones((101, 1)))[:, 0]
    w = 2 * np.pi * f_hz
    wd, t = w * np.sqrt(1 - zeta**2), h * np.arange(101)
    expected = 1 - np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t))
    np.testing.assert_allclose(x, expected, atol=1e-12)  # a constant input is exact under the hold


@pytest.mark.parametrize("delay_s", [0.0, 5e-5, 1.5e-3])
def test_constant_velocity_lags_by_the_tracking_error(delay_s: float) -> None:
    config = dynamic_config(delay_s=delay_s)
    v = 0.2  # m/s on x, −0.1 m/s on y, 0.01 m/s on z, from rest at t = 0 (a ramp command, at rest before)
    rate = np.array([v, -v / 2, 0.01])
    ramp = segments(lambda t: Pva(rate * t, rate.copy(), np.zeros(3)), 40)
    times, x = run(Scanner(config), ramp)
    late = times > 0.03  # 30 ms: ≈ 100 time constants of the x, y axes and 25 of z
    lag_s = np.array(config.scanner.tracking_error_s())
    np.testing.assert_allclose(x[late], rate * (times[late, None] - lag_s), atol=1e-9)


def test_sine_response_has_the_second_order_gain_and_phase() -> None:
    config = dynamic_config(delay_s=2e-4)
    f_sig, amp = 60.0, 1e-3
    w = 2 * np.pi * f_sig

    def sine(t: float) -> Pva:
        s, c = np.sin(w * t), np.cos(w * t)
        return Pva(amp * np.array([s, c, 0.0]), amp * w * np.array([c, -s, 0.0]),
                   -amp * w * w * np.array([s, c, 0.0]))

    times, x = run(Scanner(config), segments(sine, 60))
    wn, zeta = 2 * np.pi * 800.0, 0.7
    g = wn**2 / (wn**2 - w**2 + 2j * zeta * wn * w) * np.exp(-1j * w * 2e-4)
    late = times > 0.04
    expected = amp * np.abs(g) * np.sin(w * times[late] + np.angle(g))
    np.testing.assert_allclose(x[late, 0], expected, atol=2e-9)  # the hold's mean error h² ü/12 ≈ 1.2e-9 m


def test_response_is_clamped_to_the_field_and_saturation_is_counted_and_timed() -> None:
    scanner = Scanner(dynamic_config())
    beyond = np.array([0.03, -0.001, 0.0])  # x beyond the ±20 mm field
    outs = [scanner.step(PvaSegment.hold(k * 1_000_000, T_S, beyond), FINE_S, np.zeros((10, 3)))
            for k in range(20)]
    assert outs[-1].state_m[0] == pytest.approx(0.02, abs=1e-12)
    assert outs[-1].state_m[1] == pytest.approx(-0.001, abs=1e-9)
    # the first 50 µs (the delay) the scanner still sees the rest before the first command
    assert [o.saturated_time_s for o in outs] == pytest.approx([T_S - 5e-5] + [T_S] * 19, abs=1e-12)
    assert [o.saturation_onsets for o in outs] == [1] + [0] * 19
    assert np.max(np.abs([o.tcp_actual_m[:, 0] for o in outs])) <= 0.02


def test_no_command_rests_at_zero_and_an_ideal_scanner_follows_the_command_exactly() -> None:
    dynamic = Scanner(dynamic_config())
    out = dynamic.step(None, FINE_S, np.ones((10, 3)))
    np.testing.assert_array_equal(out.tcp_actual_m, np.ones((10, 3)))
    command = PvaSegment(0, T_S, Pva.rest(np.zeros(3)), Pva(np.array([1e-4, 0, 0]), np.zeros(3), np.zeros(3)))
    ideal = Scanner(load_config()).step(command, FINE_S, np.zeros((10, 3)))
    lagging = dynamic.step(command, FINE_S, np.zeros((10, 3)))
    np.testing.assert_allclose(ideal.tcp_actual_m, command.positions(FINE_S + T_S), atol=1e-15)
    assert 0.5 * ideal.state_m[0] < lagging.state_m[0] < 0.8 * ideal.state_m[0]  # 0.33 ms lag on a 1 ms move
