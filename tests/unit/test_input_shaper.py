"""Input shapers: ZV and EI as their definitions say, the shaped command as the convolution of the path."""

from __future__ import annotations

import numpy as np
import pytest

from compensator_node.input_shaper import InputShaper, ei_shaper, residual_vibration, zv_shaper
from compensator_node.strategy import SensorFrame
from hybridpos.pva import Pva, PvaSegment

F_HZ, ZETA, T = 15.9, 0.078, 1e-3


def test_zv_cancels_its_mode_and_ei_keeps_the_vibration_below_its_tolerance_over_a_wider_band() -> None:
    zv, ei = zv_shaper(F_HZ, ZETA), ei_shaper(F_HZ, ZETA)
    for A, delays in (zv, ei):
        assert A.sum() == pytest.approx(1.0) and np.all(A > 0) and np.all(np.diff(delays) > 0) and delays[0] == 0
    assert residual_vibration(*zv, F_HZ, ZETA) == pytest.approx(0.0, abs=1e-12)
    assert residual_vibration(*ei, F_HZ, ZETA) == pytest.approx(0.05, abs=0.01)  # EI: V = 5 % at f
    for scale in (0.85, 1.15):  # ±15 %: EI below its tolerance, ZV well above it
        assert residual_vibration(*ei, F_HZ * scale, ZETA) < 0.06 < residual_vibration(*zv, F_HZ * scale, ZETA)
    assert zv[1][-1] == pytest.approx(0.5 / (F_HZ * np.sqrt(1 - ZETA**2)))
    assert ei[1][-1] == pytest.approx(1.0 / (F_HZ * np.sqrt(1 - ZETA**2)))


def _path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x: a smooth start from rest (t³ for t >= 0), y: at rest."""
    x = np.where(t > 0, t**3, 0.0)
    v = np.where(t > 0, 3 * t**2, 0.0)
    a = np.where(t > 0, 6 * t, 0.0)
    zero = np.zeros_like(t)
    return np.stack([x, zero, zero], -1), np.stack([v, zero, zero], -1), np.stack([a, zero, zero], -1)


def test_the_axes_get_the_path_convolved_with_the_shaper_and_the_scanner_zero() -> None:
    A, delays = ei_shaper(F_HZ, ZETA)
    shaper = InputShaper("input_shaper_ei", {0: (A, delays)}, T)
    frame = SensorFrame(0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    previous = None
    for k in range(120):
        t = np.array([k * T, (k + 1) * T])
        p, v, a = _path(t)
        setpoint = PvaSegment(k * 1_000_000, T, Pva(p[0], v[0], a[0]), Pva(p[1], v[1], a[1]))
        axes, scanner = shaper.step(setpoint, frame)
        assert np.all(scanner.start.p == 0) and np.all(scanner.end.p == 0)
        for end, tk in ((axes.start, t[0]), (axes.end, t[1])):
            ps, vs, as_ = (sum(w * x for w, x in zip(A, q)) for q in zip(*(_path(np.array([tk - d])) for d in delays)))
            np.testing.assert_allclose(end.p, ps[0], rtol=1e-9, atol=1e-15)
            np.testing.assert_allclose(end.v, vs[0], rtol=1e-9, atol=1e-13)
            np.testing.assert_allclose(end.a, as_[0], rtol=1e-9, atol=1e-11)
        if previous is not None:  # continuous: each command starts where the last one ended
            np.testing.assert_array_equal(axes.start.p, previous.end.p)
        previous = axes
