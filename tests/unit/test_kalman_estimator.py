"""Per-axis Kalman error estimator: disturbance model, steady-state gain, filterpy full form vs fast form."""

import numpy as np
import pytest

from compensator_node.kalman import (
    AugmentedSystem,
    FullEstimator,
    NoiseModel,
    SteadyStateEstimator,
    augment,
    steady_state_gain,
)
from compensator_node.synthetic import two_mass_drive

PLANT = two_mass_drive()
MODEL = PLANT.model
NOISE = NoiseModel(measurement_std=(1e-8, 1e-2), input_std=1e-6, force_step_std=1.0, bias_step_std=1e-4)


def _system() -> AugmentedSystem:
    return augment(MODEL, ("lin", "acc"), "tcp", PLANT.disturbance_b, NOISE, PLANT.disturbance_d, "acc")


def _run(estimator: SteadyStateEstimator | FullEstimator, force_n: float, bias_m_s2: float, cycles: int,
         noise: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Drive the true plant with r = 1 mm sin(2π 5 Hz t) and a force step at cycle 500.

    Returns per cycle the estimate (ê_k, ê_k+1, ê_k+2) and the true TCP position x2 at k, k+1."""
    rng = np.random.default_rng(7)
    x = np.zeros(4)
    r = 1e-3 * np.sin(2 * np.pi * 5.0 * np.arange(cycles + 1) * MODEL.period_s)
    est, truth = np.empty((cycles, 3)), np.empty((cycles, 2))
    for k in range(cycles):
        y = MODEL.C @ x
        meas = np.array([y[0], y[1] + bias_m_s2])
        if noise:
            meas = meas + rng.normal(0.0, NOISE.measurement_std)
        est[k] = estimator.step(meas, r[k:k + 1])
        truth[k, 0] = y[2]
        x = MODEL.A @ x + MODEL.B[:, 0] * r[k] + PLANT.disturbance_b * (force_n if k >= 500 else 0.0)
        truth[k, 1] = (MODEL.C @ x)[2]
    return est, truth


def test_steady_state_gain_matches_closed_form_for_a_measured_random_walk() -> None:
    """z_{k+1} = z_k + w, y = z + v: prior P = (q + √(q² + 4 q r)) / 2, K = P / (P + r)."""
    q, r = 0.3, 2.0
    one = np.eye(1)
    system = AugmentedSystem(one, np.zeros((1, 1)), one, one, q * one, r * one, 0)
    K, P = steady_state_gain(system)
    p_exact = (q + np.sqrt(q * q + 4 * q * r)) / 2
    assert P[0, 0] == pytest.approx(p_exact, rel=1e-12)
    assert K[0, 0] == pytest.approx(p_exact / (p_exact + r), rel=1e-12)


def test_filterpy_gain_converges_to_the_riccati_gain() -> None:
    system = _system()
    full = FullEstimator(system, P0=np.eye(system.dim) * 1e-2)
    _run(full, 0.0, 0.0, 3000)
    K, _ = steady_state_gain(system)
    np.testing.assert_allclose(full.kf.K, K, rtol=1e-6, atol=1e-9 * np.abs(K).max())


def test_full_and_steady_state_forms_give_the_same_estimates() -> None:
    """Both started from the Riccati covariance, on noisy measurements: estimates agree to 1e-12 m."""
    est_full, _ = _run(FullEstimator(_system()), 300.0, 0.05, 2000, noise=True)
    est_fast, _ = _run(SteadyStateEstimator(_system()), 300.0, 0.05, 2000, noise=True)
    assert np.abs(est_full - est_fast).max() < 1e-12


def test_constant_force_and_accelerometer_bias_give_zero_steady_state_estimate_error() -> None:
    estimator = SteadyStateEstimator(_system())
    est, truth = _run(estimator, 300.0, 0.05, 3000)
    steady = slice(2000, None)
    assert np.abs(est[steady, 0] - truth[steady, 0]).max() < 1e-12
    assert np.abs(est[steady, 1] - truth[steady, 1]).max() < 1e-12  # the prediction for t_k+1
    d, beta = estimator.state[-2:]
    assert d == pytest.approx(300.0, rel=1e-9) and beta == pytest.approx(0.05, rel=1e-9)
    assert np.abs(est[:2000, 0] - truth[:2000, 0]).max() > 1e-8  # the force step was seen


def test_estimate_error_with_sensor_noise_is_unbiased_and_small() -> None:
    est, truth = _run(SteadyStateEstimator(_system()), 300.0, 0.05, 4000, noise=True)
    err = est[2000:, 0] - truth[2000:, 0]
    assert abs(err.mean()) < 1e-8 and err.std() < 5e-8


def test_hold_skips_the_update_and_predicts_with_the_model() -> None:
    system = _system()
    estimator = SteadyStateEstimator(system)
    _run(estimator, 300.0, 0.05, 600)
    z = estimator.state
    u = np.array([2e-4])
    e0, e1, e2 = estimator.hold(u)
    z1 = system.F @ z + system.G @ u
    np.testing.assert_allclose(estimator.state, z1, rtol=1e-13, atol=1e-18)
    assert (e0, e1, e2) == pytest.approx(
        [(system.H_err @ z)[0], (system.H_err @ z1)[0], (system.H_err @ (system.F @ z1 + system.G @ u))[0]],
        rel=1e-12)


def test_model_with_feedthrough_on_a_measurement_is_refused() -> None:
    bad = MODEL.__class__(MODEL.A, MODEL.B, MODEL.C, np.ones_like(MODEL.D), MODEL.period_s,
                          MODEL.input_names, MODEL.output_names)
    with pytest.raises(ValueError, match="strictly proper"):
        augment(bad, ("lin", "acc"), "tcp", PLANT.disturbance_b, NOISE)
