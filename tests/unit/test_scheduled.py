"""Scheduled Kalman strategies: schedule weights, the estimator bank against the fixed strategy, bumplessness."""

import numpy as np
import pytest

from compensator_node.kalman_strategy import KalmanAcc
from compensator_node.registry import STRATEGY_NAMES
from compensator_node.scheduled import KalmanAccScheduled, schedule_weights
from compensator_node.statespace import StateSpaceModel
from compensator_node.strategy import SensorFrame
from compensator_node.synthetic import two_mass_drive
from hybridpos.config import load_config
from hybridpos.contract import GRAVITY_M_S2
from hybridpos.pva import Pva, PvaSegment
from tests.unit.wiring import MONITOR_OFF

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
    assert {"kalman_acc_scheduled", "kalman_current_scheduled"} <= set(STRATEGY_NAMES)


def test_at_a_grid_point_the_bank_outputs_that_models_estimator_alone():
    bank = {-0.8: {a: SOFT for a in range(3)}, 0.0: {a: STIFF for a in range(3)}}
    alone = _scanner_p0(KalmanAccScheduled(CONFIG, {-0.8: bank[-0.8]}, monitor=MONITOR_OFF), _frames(300, -0.8))
    sched = _scanner_p0(KalmanAccScheduled(CONFIG, bank, monitor=MONITOR_OFF), _frames(300, -0.8))
    assert np.abs(alone).max() > 1e-6
    np.testing.assert_allclose(sched, alone, rtol=0, atol=1e-15)


def test_between_grid_points_the_output_is_the_blend_of_the_single_model_estimates():
    bank = {-0.8: {a: SOFT for a in range(3)}, 0.0: {a: STIFF for a in range(3)}}
    soft = _scanner_p0(KalmanAccScheduled(CONFIG, {-0.8: bank[-0.8]}, monitor=MONITOR_OFF), _frames(200, -0.2))
    stiff = _scanner_p0(KalmanAccScheduled(CONFIG, {0.0: bank[0.0]}, monitor=MONITOR_OFF), _frames(200, -0.2))
    sched = _scanner_p0(KalmanAccScheduled(CONFIG, bank, monitor=MONITOR_OFF), _frames(200, -0.2))
    np.testing.assert_allclose(sched, 0.25 * soft + 0.75 * stiff, rtol=0, atol=1e-15)


def test_a_single_model_bank_is_the_fixed_strategy():
    """Same estimator and the same settled start as kalman_acc (the bank only folds the means differently)."""
    fixed = _scanner_p0(KalmanAcc(CONFIG, {a: SOFT for a in range(3)}), _frames(600, -0.8))
    single = _scanner_p0(KalmanAccScheduled(CONFIG, {-0.8: {a: SOFT for a in range(3)}}), _frames(600, -0.8))
    assert np.abs(fixed).max() > 1e-6
    np.testing.assert_allclose(single, fixed, rtol=0, atol=1e-12)


def test_blending_is_bumpless_while_y_sweeps_and_switching_steps():
    """Y sweeping across the grid: the blended output changes per cycle no more than at a fixed y."""
    bank = {-0.8: {a: SOFT for a in range(3)}, 0.0: {a: STIFF for a in range(3)}}
    blend = _scanner_p0(KalmanAccScheduled(CONFIG, bank, monitor=MONITOR_OFF), _frames(400, -0.8, 2.0))
    switch = _scanner_p0(KalmanAccScheduled(CONFIG, bank, mode="switch", monitor=MONITOR_OFF), _frames(400, -0.8, 2.0))
    still = _scanner_p0(KalmanAccScheduled(CONFIG, bank, monitor=MONITOR_OFF), _frames(400, -0.4, 2.0))
    step_blend, step_still = np.abs(np.diff(blend[100:], axis=0)).max(), np.abs(np.diff(still[100:], axis=0)).max()
    assert step_blend < 1.1 * step_still
    jump = np.abs(np.diff(switch[195:206], axis=0)).max()  # the switch at y = -0.4 (k = 200)
    assert jump > 1.5 * step_still


def test_dc_constraint_sets_the_velocity_gain_and_keeps_the_poles():
    from compensator_node.identify import constrain_velocity_dc_gain

    target = np.array([1e-6, 0.0, -3e-6])
    fixed = constrain_velocity_dc_gain(SOFT, target)
    g = fixed.frequency_response(np.array([0.0]))[0][:, 1].real
    np.testing.assert_allclose(g, target, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(fixed.A, SOFT.A)
    np.testing.assert_array_equal(fixed.B[:, 0], SOFT.B[:, 0])
    assert fixed.metadata["velocity_dc_constrained"] is True


def test_scheduled_strategy_loads_its_grid_from_a_model_directory(tmp_path):
    from compensator_node.model_store import SCHEDULE_Y_M
    from compensator_node.registry import make_strategy
    from compensator_node.statespace import ModelFileError, model_stem, save_model
    from compensator_node.strategy import StrategySettings

    settings = StrategySettings(strategy="kalman_acc_scheduled", model_dir=str(tmp_path))
    with pytest.raises(ModelFileError, match="not found"):
        make_strategy(settings, CONFIG)
    for y in SCHEDULE_Y_M:
        for axis in "xyz":
            meta = {"axis": axis, "signal": "acc", "plant_config_hash": CONFIG.config_hash(), "at_y_m": y}
            save_model(SOFT.with_metadata(**meta), tmp_path, model_stem(axis, "acc", y))
    strategy = make_strategy(settings, CONFIG)
    assert strategy.name == "kalman_acc_scheduled" and strategy.grid_m == tuple(SCHEDULE_Y_M)


@pytest.mark.slow
def test_schedule_identification_gives_the_velocity_dc_gain_of_both_runs():
    """x at y = −0.8 m: without the constraint the fitted v DC gain of y_err − y_lin is far off (≈ 360 µm per
    m/s at order 9); with it, it is the ±v0 runs' value (≈ 1 µm per m/s) and y_acc has none."""
    from hybridpos.identification import identify_axis
    from hybridpos.model_cache import SCHEDULE_IDENTIFICATION
    from sim_node.plant import Plant

    result = identify_axis(Plant(CONFIG), CONFIG, 0, "acc", SCHEDULE_IDENTIFICATION, at_y_m=-0.8)
    g = result.model.frequency_response(np.array([0.0]))[0][:, 1].real
    np.testing.assert_allclose(g, result.model.metadata["velocity_dc_gain_target"], rtol=1e-9, atol=1e-12)
    assert abs(g[2] - g[0]) < 10e-6 and abs(g[1]) < 0.05
    assert result.fit_percent["err"] > 98.0
