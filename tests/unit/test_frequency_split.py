"""frequency_split: causal low-pass to the axes, remainder to the scanner (DESIGN §5); the low-pass against
scipy.signal's Butterworth filters at the 1 kHz control rate."""

from collections.abc import Callable

import numpy as np
import pytest
from scipy import signal

from compensator_node.registry import make_strategy
from compensator_node.strategy import SensorFrame, StrategySettings
from hybridpos.config import load_config
from hybridpos.pva import Pva, PvaSegment

T = 1e-3
SPEED_M_S = 0.35  # 21 m/min


def _ramp_at(t: float) -> Pva:
    v = np.array([SPEED_M_S, 0.0, 0.0])
    return Pva(v * t, v, np.zeros(3))


def _ramp(k: int) -> PvaSegment:
    return PvaSegment(k * 1_000_000, T, _ramp_at(k * T), _ramp_at((k + 1) * T))


FRAME = SensorFrame(0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
SINE_M, SINE_HZ = 0.01, 5.0
W = 2 * np.pi * SINE_HZ


def _sine(t: float) -> Pva:
    x = np.array([1.0, 0.0, 0.0]) * SINE_M
    return Pva(x * np.sin(W * t), x * W * np.cos(W * t), -x * W * W * np.sin(W * t))


def _axis_x(order: int, cutoff_hz: float, path: Callable[[float], Pva], n: int) -> np.ndarray:
    """The x axis command at t_1 … t_n: the strategy fed the path's two-point PVA period by period."""
    strategy = make_strategy(StrategySettings("frequency_split", order, cutoff_hz), load_config())
    return np.array([strategy.step(PvaSegment(k * 1_000_000, T, path(k * T), path((k + 1) * T)), FRAME)[0].end.p[0]
                     for k in range(n)])


@pytest.mark.parametrize("order", [1, 2])
def test_the_low_pass_is_scipys_butterworth_filter_on_a_ramp_and_a_sine(order: int) -> None:
    """Reference: scipy.signal.butter(order, 2π·3 Hz, analog=True) (ω/(s+ω); ω²/(s² + √2ωs + ω²)), both from rest.
    - ramp through scipy.signal.lsim on the 1 kHz samples: lsim holds the input linear between samples, which
      a ramp is, so both integrate the same input exactly: agreement to rounding (1e-12 m on 1 m of ramp);
    - sine (10 mm, 5 Hz) from rest through lsim: the linear hold misses the sine by at most A ω² T²/8 between
      samples, the filter passes at most ‖h‖₁ times that (‖h‖₁ from scipy.signal.impulse: 1.00, 1.09);
    - the same sine after 2 s against the steady state A |H(jω)| sin(ωt + ∠H) of scipy.signal.freqs: exact but
      for the start transient (≤ A), decayed by then to e^{−ζω_c · 2 s} ≤ 3e-12 (ζω_c = 18.8, 13.3 1/s), and
      rounding (measured 1e-16 / 2e-14 m): 1e-12 m."""
    b, a = signal.butter(order, 2 * np.pi * 3.0, analog=True)
    n = 3000
    t = np.arange(n + 1) * T
    ramp = _axis_x(order, 3.0, _ramp_at, n)
    np.testing.assert_allclose(ramp, signal.lsim((b, a), SPEED_M_S * t, t)[1][1:], rtol=0, atol=1e-12)
    sine = _axis_x(order, 3.0, _sine, n)
    h_t = np.linspace(0.0, 5.0, 200_001)
    h_l1 = np.trapezoid(np.abs(signal.impulse((b, a), T=h_t)[1]), h_t)
    bound = h_l1 * SINE_M * W**2 * T**2 / 8
    np.testing.assert_allclose(sine, signal.lsim((b, a), SINE_M * np.sin(W * t), t)[1][1:], rtol=0, atol=bound)
    h = signal.freqs(b, a, worN=[W])[1][0]
    settled = t[1:] >= 2.0
    steady = SINE_M * abs(h) * np.sin(W * t[1:] + np.angle(h))
    np.testing.assert_allclose(sine[settled], steady[settled], rtol=0, atol=1e-12)


@pytest.mark.parametrize(("order", "cutoff_hz", "lag_mm"),
                         [(1, 1.0, 55.70), (1, 3.0, 18.57), (2, 3.0, 26.26)])
def test_steady_lag_on_a_ramp_is_the_filter_delay(order: int, cutoff_hz: float, lag_mm: float) -> None:
    """First order lags v/(2πf) (≈ 56 mm at 1 Hz, 18.6 mm at 3 Hz); Butterworth order 2 lags √2·v/(2πf)."""
    strategy = make_strategy(StrategySettings("frequency_split", order, cutoff_hz), load_config())
    for k in range(8000):
        setpoint = _ramp(k)
        axes, scanner = strategy.step(setpoint, FRAME)
    assert scanner.end.p[0] * 1e3 == pytest.approx(lag_mm, abs=0.01)
    assert axes.end.v[0] == pytest.approx(SPEED_M_S, rel=1e-6)


@pytest.mark.parametrize("order", [1, 2])
def test_axis_plus_scanner_equals_the_path(order: int) -> None:
    strategy = make_strategy(StrategySettings("frequency_split", order, 3.0), load_config())
    rng = np.random.default_rng(3)
    for k in range(200):
        start = Pva(*(rng.normal(scale=0.1, size=3) for _ in range(3)))
        end = Pva(*(rng.normal(scale=0.1, size=3) for _ in range(3)))
        setpoint = PvaSegment(k * 1_000_000, T, start, end)
        axes, scanner = strategy.step(setpoint, FRAME)
        total = axes + scanner
        for got, want in ((total.start, start), (total.end, end)):
            np.testing.assert_allclose(got.p, want.p, rtol=0, atol=1e-12)
            np.testing.assert_allclose(got.v, want.v, rtol=0, atol=1e-12)
            np.testing.assert_allclose(got.a, want.a, rtol=0, atol=1e-9)


def test_axis_command_is_continuous_between_periods() -> None:
    strategy = make_strategy(StrategySettings("frequency_split", 1, 3.0), load_config())
    previous = None
    for k in range(100):
        axes, _ = strategy.step(_ramp(k), FRAME)
        if previous is not None:
            np.testing.assert_array_equal(axes.start.p, previous.end.p)
            np.testing.assert_array_equal(axes.start.v, previous.end.v)
        previous = axes


def test_none_gives_the_path_to_the_axes_and_zero_to_the_scanner() -> None:
    strategy = make_strategy(StrategySettings("none"), load_config())
    setpoint = _ramp(5)
    axes, scanner = strategy.step(setpoint, FRAME)
    assert axes is setpoint
    np.testing.assert_array_equal(scanner.start.p, np.zeros(3))
    np.testing.assert_array_equal(scanner.end.v, np.zeros(3))
