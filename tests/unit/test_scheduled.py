"""Scheduled Kalman strategies: schedule weights, the estimator bank against the fixed strategy, bumplessness."""

import numpy as np
import pytest
from hybridpos.config import load_config
from hybridpos.contract import GRAVITY_M_S2
from hybridpos.pva import Pva, PvaSegment

from compensator_node.kalman_strategy import KalmanAcc
from compensator_node.scheduled import KalmanAccScheduled, schedule_weights
from compensator_node.statespace import StateSpaceModel
from compensator_node.strategies import STRATEGIES, SensorFrame
from compensator_node.synthetic import two_mass_drive

CONFIG = load_config()
T = CONFIG.timing.control_period_s


def _model(spring_n_m: float) -> StateSpaceModel:
    """A stable (a*, v*) → (lin, acc, err) model standing in for one identified at some y."""
    base = two_mass_drive(period_s=T, spring_n_m=spring_n_m).model
    meta = {"output_means": [1e-6, 0.01, 2e-6], "input_mean": [0.1, 0.05]}
    return StateSpaceModel(base.A, np.hstack([base.B * 1e-3, base.B * 1e-2]), base.C, np.zeros((3, 2)), T,
                           ("a_cmd", "v_cmd"), ("lin", "acc", "err"), meta)


SOFT, STIFF = _model(0.6e7), _model(1.2e7)


def _frames(cycles: int, y0_m: float, vy_m_s: float = 0.0):
    """Setpoints of a smooth path (x, z sinusoidal, Y at y0 + vy·t) and noisy sensor frames following them."""
    w = 2 * np.pi * 3.0
    rng = np.random.default_rng(3)
    offset = np.array([0.0, 1.0, 0.0])

    def pva(t: float) -> Pva:
        xz = 1.0 - offset  # x and z oscillate, Y moves at constant speed
        return Pva(0.01 * np.sin(w * t) * xz + (y0_m + vy_m_s * t) * offset,
                   0.01 * w * np.cos(w * t) * xz + vy_m_s * offset, -0.01 * w * w * np.sin(w * t) * xz)
    for k in range(cycles):
        sp = PvaSegment(k * 1_000_000, T, pva(k * T), pva((k + 1) * T))
        scale = sp.start.p + 1e-6 * rng.standard_normal(3) * (1 - offset)  # Y reads its setpoint exactly
        sf = sp.start.a + 0.01 * rng.standard_normal(3) + np.array([0.0, 0.0, GRAVITY_M_S2])
        yield sp, SensorFrame(k * 1_000_000, scale, sp.start.v, sf, np.zeros(3))


def _scanner_p0(strategy, frames) -> np.ndarray:
    return np.array([strategy.step(sp, f)[1].start.p for sp, f in frames])


def test_blend_weights_are_hat_functions_clamped_at_the_grid_ends():
    grid = (-0.8, 0.0, 0.8)
    np.testing.assert_allclose(schedule_weights(-0.2, grid), [0.25, 0.75, 0.0], atol=1e-15)
    np.testing.assert_allclose(schedule_weights(0.8, grid), [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(schedule_weights(-0.95, grid), [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(schedule_weights(0.5, grid, "switch"), [0.0, 0.0, 1.0], atol=0)
    for y in np.linspace(-1, 1, 41):
        assert schedule_weights(y, grid).sum() == pytest.approx(1.0, abs=1e-15)


def test_scheduled_strategies_are_known_names():
    assert {"kalman_acc_scheduled", "kalman_current_scheduled"} <= set(STRATEGIES)


def test_at_a_grid_point_the_bank_equals_the_fixed_strategy_on_that_model():
    """Each estimator of the bank runs exactly as the fixed one; at y on the grid only that one is output."""
    bank = {-0.8: {a: SOFT for a in range(3)}, 0.0: {a: STIFF for a in range(3)}}
    fixed = _scanner_p0(KalmanAcc(CONFIG, {a: SOFT for a in range(3)}), _frames(300, -0.8))
    sched = _scanner_p0(KalmanAccScheduled(CONFIG, bank), _frames(300, -0.8))
    assert np.abs(fixed).max() > 1e-6
    np.testing.assert_allclose(sched, fixed, rtol=0, atol=1e-15)


def test_between_grid_points_the_output_is_the_blend_of_the_fixed_estimates():
    bank = {-0.8: {a: SOFT for a in range(3)}, 0.0: {a: STIFF for a in range(3)}}
    soft = _scanner_p0(KalmanAcc(CONFIG, {a: SOFT for a in range(3)}), _frames(200, -0.2))
    stiff = _scanner_p0(KalmanAcc(CONFIG, {a: STIFF for a in range(3)}), _frames(200, -0.2))
    sched = _scanner_p0(KalmanAccScheduled(CONFIG, bank), _frames(200, -0.2))
    np.testing.assert_allclose(sched, 0.25 * soft + 0.75 * stiff, rtol=0, atol=1e-15)


def test_blending_is_bumpless_while_y_sweeps_and_switching_steps():
    """Y sweeping across the grid: the blended output changes per cycle no more than at a fixed y."""
    bank = {-0.8: {a: SOFT for a in range(3)}, 0.0: {a: STIFF for a in range(3)}}
    blend = _scanner_p0(KalmanAccScheduled(CONFIG, bank), _frames(400, -0.8, 2.0))
    switch = _scanner_p0(KalmanAccScheduled(CONFIG, bank, mode="switch"), _frames(400, -0.8, 2.0))
    still = _scanner_p0(KalmanAccScheduled(CONFIG, bank), _frames(400, -0.4, 2.0))
    step_blend, step_still = np.abs(np.diff(blend[100:], axis=0)).max(), np.abs(np.diff(still[100:], axis=0)).max()
    assert step_blend < 1.1 * step_still
    jump = np.abs(np.diff(switch[195:206], axis=0)).max()  # the switch at y = -0.4 (k = 200)
    assert jump > 1.5 * step_still
