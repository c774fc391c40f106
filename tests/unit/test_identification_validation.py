"""Identification's validation on the mousehole (issue 6): the planned path driven on the plant, NRMSE per output."""

import numpy as np
import pytest

from compensator_node.identify import OUTPUT_NAMES
from compensator_node.statespace import StateSpaceModel
from hybridpos.config import load_config
from hybridpos.identification import Driver, _mousehole_fit


def _silent_model(signal: str) -> StateSpaceModel:
    """A stable model whose outputs are always 0: its NRMSE fit is exactly 0 % on any record."""
    return StateSpaceModel(np.array([[0.5]]), np.ones((1, 2)), np.zeros((3, 1)), np.zeros((3, 2)), 1e-3,
                           ("a_cmd", "v_cmd"), OUTPUT_NAMES[signal])


def test_mousehole_fit_scores_every_output_of_x_and_leaves_z_out() -> None:
    from sim_node.plant import Plant

    config = load_config()
    driver = Driver(Plant(config), config.timing.control_period_s)
    fits, record = _mousehole_fit(driver, config, 0, "acc", None, 250.0, _silent_model("acc"), 40, None)
    assert fits == pytest.approx({"lin": 0.0, "acc": 0.0, "err": 0.0}, abs=0.05)  # means removed before burn-in
    assert record.u.shape == (len(record.y), 2) and record.y.shape[1] == 3
    assert driver.position_m[0] == pytest.approx(0.08, abs=1e-9)  # the plant ran the mousehole to its end
    assert _mousehole_fit(driver, config, 2, "acc", None, 80.0, _silent_model("acc"), 40, None) is None
