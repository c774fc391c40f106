"""frequency_split: causal low-pass to the axes, remainder to the scanner (DESIGN §5)."""

import numpy as np
import pytest

from compensator_node.registry import make_strategy
from compensator_node.strategy import SensorFrame, StrategySettings
from hybridpos.config import load_config
from hybridpos.pva import Pva, PvaSegment

T = 1e-3
SPEED_M_S = 0.35  # 21 m/min


def _ramp(k: int) -> PvaSegment:
    t0, t1 = k * T, (k + 1) * T
    v = np.array([SPEED_M_S, 0.0, 0.0])
    return PvaSegment(k * 1_000_000, T, Pva(v * t0, v, np.zeros(3)), Pva(v * t1, v, np.zeros(3)))


FRAME = SensorFrame(0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))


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
