"""Every Kalman estimator starts settled: the machine stands at rest before the first stamp (DESIGN §5)."""

import numpy as np
import pytest

from compensator_node.kalman_strategy import KalmanAcc
from compensator_node.scheduled import KalmanAccScheduled
from compensator_node.statespace import StateSpaceModel
from compensator_node.strategy import SensorFrame
from compensator_node.synthetic import two_mass_drive
from hybridpos.config import load_config
from hybridpos.contract import GRAVITY_M_S2
from hybridpos.pva import PvaSegment

CONFIG = load_config()
T = CONFIG.timing.control_period_s


def _model() -> StateSpaceModel:
    """A stable (a*, v*) → (lin, acc, err) model whose identification means are away from rest."""
    base = two_mass_drive(period_s=T, spring_n_m=0.6e7).model
    meta = {"output_means": [1e-6, 0.01, 2e-6], "input_mean": [0.1, 0.05]}
    return StateSpaceModel(base.A, np.hstack([base.B * 1e-3, base.B * 1e-2]), base.C, np.zeros((3, 2)), T,
                           ("a_cmd", "v_cmd"), ("lin", "acc", "err"), meta)


BUILD = {"kalman_acc": lambda m: KalmanAcc(CONFIG, {a: m for a in range(3)}),
         "kalman_acc_scheduled": lambda m: KalmanAccScheduled(CONFIG, {0.0: {a: m for a in range(3)}})}


@pytest.mark.parametrize("strategy", sorted(BUILD))
def test_at_rest_the_estimate_is_the_models_steady_state_from_the_first_cycle(strategy: str) -> None:
    """At rest with an input away from the identification mean (and sensor offsets the disturbance states
    explain), the estimate is the model's steady state from the first cycle on: no transient through the
    model's slow poles."""
    model = _model()
    u_dev = -np.asarray(model.metadata["input_mean"])
    x_ss = np.linalg.solve(np.eye(model.order) - model.A, model.B @ u_dev)
    y = model.C @ x_ss + np.asarray(model.metadata["output_means"])
    offsets = np.array([3e-7, 0.02])  # a scale offset (force state d) and an accelerometer bias (β)
    p = np.array([0.1, 0.0, 0.05])
    strategy_ = BUILD[strategy](model)
    estimates = []
    for k in range(100):
        frame = SensorFrame(k * 1_000_000, p + y[0] + offsets[0], np.zeros(3),
                            y[1] + offsets[1] + np.array([0.0, 0.0, GRAVITY_M_S2]), np.zeros(3))
        estimates.append(-strategy_.step(PvaSegment.hold(k * 1_000_000, T, p), frame)[1].start.p)
    np.testing.assert_allclose(np.array(estimates), y[2] + offsets[0], rtol=0, atol=1e-12)
