"""Pre-compensation of the dynamic scanner: the inverse model makes the scanner follow the wanted deflection."""

from collections.abc import Callable

import numpy as np
import pytest

from compensator_node.precompensation import Precompensated, ScannerInverse
from compensator_node.registry import make_strategy
from compensator_node.strategy import SensorFrame, StrategySettings
from hybridpos.config import load_config
from hybridpos.errors import BadInputError
from hybridpos.pva import Pva, PvaSegment
from scanner_node.scanner import Scanner

T_S = 1e-3
FINE_S = -1e-4 * np.arange(9, -1, -1)
DYNAMIC = {"scanner": {"mode": "dynamic"}}


def tracking_error(wanted: Callable[[float], Pva], precompensate: bool, n: int = 80) -> np.ndarray:
    """|realised − wanted| at the fine times of cycles 40 … n (the start transient has decayed)."""
    config = load_config(overrides=DYNAMIC)
    scanner, inverse = Scanner(config), ScannerInverse(config.scanner)
    errors = []
    for k in range(1, n + 1):
        seg = PvaSegment((k - 1) * 1_000_000, T_S, wanted((k - 1) * T_S), wanted(k * T_S))
        out = scanner.step(inverse.apply(seg) if precompensate else seg, FINE_S, np.zeros((10, 3)))
        if k > 40:
            errors.append(out.tcp_actual_m - np.array([wanted(k * T_S + t).p for t in FINE_S]))
    return np.abs(np.concatenate(errors))


def sine(f_hz: float, amp_m: float) -> Callable[[float], Pva]:
    w = 2 * np.pi * f_hz

    def at(t: float) -> Pva:
        s, c = np.sin(w * t), np.cos(w * t)
        return Pva(amp_m * np.array([s, c, 0.3 * s]), amp_m * w * np.array([c, -s, 0.3 * c]),
                   -amp_m * w * w * np.array([s, c, 0.3 * s]))

    return at


def test_inverse_cancels_the_lag_of_a_20_hz_vibration_compensation() -> None:
    wanted = sine(20.0, 2e-3)  # the Kalman strategy's scanner command on the mousehole: mm at the bridge mode
    plain, pre = tracking_error(wanted, False), tracking_error(wanted, True)
    assert plain[:, :2].max() == pytest.approx(2e-3 * 2 * np.pi * 20 * 3.285e-4, rel=0.02)  # ≈ 83 µm: ω A c₁
    assert pre[:, :2].max() < 2e-8 and pre[:, 2].max() < 2e-8  # x, y and the slower z: below 20 nm


def test_inverse_is_exact_on_cubic_motion() -> None:
    rate = np.array([0.1, -0.05, 0.002])
    def cubic(t: float) -> Pva:
        return Pva(rate * (t + 3 * t**2 + 40 * t**3), rate * (1 + 6 * t + 120 * t**2), rate * (6 + 240 * t))

    assert tracking_error(cubic, True).max() < 1e-10
    assert tracking_error(cubic, False).max() > 3e-5


def test_series_coefficients_match_the_inverse_transfer_function() -> None:
    inverse = ScannerInverse(load_config(overrides=DYNAMIC).scanner)
    s = 2j * np.pi * 5.0
    wn, zeta, tau = 2 * np.pi * 800.0, 0.7, 5e-5
    exact = np.exp(s * tau) * (1 + 2 * zeta * s / wn + (s / wn) ** 2)
    series = 1 + inverse.c1[0] * s + inverse.c2[0] * s**2 + inverse.c3[0] * s**3
    c4 = tau**4 / 24 + zeta * tau**3 / (3 * wn) + tau**2 / (2 * wn**2)  # the first term left out
    assert abs(series - exact) == pytest.approx(abs(c4 * s**4), rel=1e-3)  # 5.4e-11
    assert abs(series + c4 * s**4 - exact) < 1e-13


def test_precompensation_needs_the_dynamic_scanner() -> None:
    with pytest.raises(BadInputError, match="scanner.mode is 'ideal'"):
        make_strategy(StrategySettings("none", scanner_precompensation=True), load_config())


def test_wrapper_changes_only_the_scanner_command() -> None:
    config = load_config(overrides=DYNAMIC)
    plain = make_strategy(StrategySettings("frequency_split"), config)
    wrapped = make_strategy(StrategySettings("frequency_split", scanner_precompensation=True), config)
    assert isinstance(wrapped, Precompensated) and wrapped.name == "frequency_split" and wrapped.status == "ok"
    frame = SensorFrame(0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    inverse = ScannerInverse(config.scanner)
    def p(t: float) -> Pva:
        return Pva(np.array([0.35 * t, 0.0, 0.0]), np.array([0.35, 0.0, 0.0]), np.zeros(3))

    for k in range(5):
        t0, t1 = k * T_S, (k + 1) * T_S
        setpoint = PvaSegment(k * 1_000_000, T_S, p(t0), p(t1))
        axes_a, scan_a = plain.step(setpoint, frame)
        axes_b, scan_b = wrapped.step(setpoint, frame)
        for x, y in ((axes_a, axes_b), (inverse.apply(scan_a), scan_b)):
            np.testing.assert_array_equal(x.start.p, y.start.p)
            np.testing.assert_array_equal(x.end.v, y.end.v)
