"""Identification's fit figures: NRMSE per output on both runs (a perfect and a scaled predictor), and the
validation on the mousehole: the planned path driven on the plant."""

import numpy as np
import pytest

from compensator_node.identify import INPUT_NAMES, OUTPUT_NAMES, AxisRecord, fit_percent
from compensator_node.statespace import StateSpaceModel
from compensator_node.synthetic import two_mass_drive
from hybridpos.config import load_config
from hybridpos.identification import Driver, _mousehole_fit, _mousehole_record


def _silent_model(signal: str) -> StateSpaceModel:
    """A stable model whose outputs are always 0: its NRMSE fit is exactly 0 % on any record."""
    return StateSpaceModel(np.array([[0.5]]), np.ones((1, 2)), np.zeros((3, 1)), np.zeros((3, 2)), 1e-3,
                           ("a_cmd", "v_cmd"), OUTPUT_NAMES[signal])


def test_mousehole_fit_scores_every_output_of_x_and_leaves_z_out() -> None:
    from sim_node.plant import Plant

    config = load_config()
    driver = Driver(Plant(config), config.timing.control_period_s)
    record = _mousehole_record(driver, config, 0, "acc", None, 250.0, 0.0, None)
    assert record is not None
    fits = _mousehole_fit(record, _silent_model("acc"), 40)
    assert fits == pytest.approx({"lin": 0.0, "acc": 0.0, "err": 0.0}, abs=0.05)  # means removed before burn-in
    assert record.u.shape == (len(record.y), 2) and record.y.shape[1] == 3
    assert driver.position_m[0] == pytest.approx(0.08, abs=1e-9)  # the plant ran the mousehole to its end
    assert _mousehole_record(driver, config, 2, "acc", None, 80.0, 0.0, None) is None


def _drive_model(scale: float = 1.0) -> StateSpaceModel:
    """The two-mass drive (compensator_node.synthetic) with two inputs, outputs scaled by `scale`."""
    true = two_mass_drive().model
    return StateSpaceModel(true.A, np.hstack([true.B, 0.5 * true.B]), scale * true.C, np.zeros((3, 2)),
                           true.period_s, INPUT_NAMES, OUTPUT_NAMES["acc"])


def _zero_mean_record(model: StateSpaceModel, seed: int, n: int = 3000) -> AxisRecord:
    """A run whose inputs and whose model response both have zero mean (so that the mean removal of fit_percent
    leaves the response as it is), recorded with arbitrary offsets on u and y. By linearity: a random input
    minus the combination of three more that cancels its response's mean per output."""
    rng = np.random.default_rng(seed)
    signals = [s - s.mean(axis=0) for s in np.repeat(rng.normal(size=(4, n // 10, 2)), 10, axis=1)]
    means = np.array([model.simulate(s).mean(axis=0) for s in signals])
    u = signals[0] - np.tensordot(np.linalg.solve(means[1:].T, means[0]), np.array(signals[1:]), axes=1)
    return AxisRecord(u + [0.2, -0.1], model.simulate(u) + [1.0, 2.0, 3.0])


def test_fit_percent_is_100_for_the_model_that_made_the_data_and_known_for_a_scaled_one() -> None:
    """Outputs scaled by s miss by (1 − s) y on zero-mean data: NRMSE |1 − s|, fit 100 (1 − |1 − s|)."""
    model = _drive_model()
    ident, valid = _zero_mean_record(model, 1), _zero_mean_record(model, 2)
    perfect = fit_percent(model, ident, valid, 20, OUTPUT_NAMES["acc"])
    assert perfect == {run: pytest.approx(dict.fromkeys(OUTPUT_NAMES["acc"], 100.0), abs=1e-9)
                       for run in ("identification", "validation")}
    for s, fit in ((0.9, 90.0), (1.3, 70.0)):
        scaled = fit_percent(_drive_model(s), ident, valid, 0, OUTPUT_NAMES["acc"])
        assert scaled == {run: pytest.approx(dict.fromkeys(OUTPUT_NAMES["acc"], fit), abs=1e-9)
                          for run in ("identification", "validation")}
