"""Identification on the reference plant (slow): model quality and the model file round trip."""

from pathlib import Path

import pytest

from compensator_node.statespace import load_model, model_stem, save_model
from hybridpos.config import load_config
from hybridpos.identification import identify_axis


@pytest.mark.slow
def test_x_axis_acc_model_validates_above_98_percent_and_loads_back(tmp_path: Path) -> None:
    from sim_node.plant import Plant

    config = load_config()
    result = identify_axis(Plant(config), config, 0, "acc")
    assert min(result.fit_percent.values()) > 98.0  # measured 99.6 (lin), 99.8 (acc), 99.5 (err)
    # the mousehole moves x and y together and starts and stops in stiction: measured 80.4 / 85.5 / 85.9 %
    assert min(result.model.metadata["fit_percent"]["mousehole"].values()) > 75.0
    path = save_model(result.model, tmp_path, model_stem("x", "acc"))
    loaded = load_model(path, period_s=config.timing.control_period_s, axis="x", signal="acc",
                        config_hash=config.config_hash())
    assert loaded.order == result.model.order
