"""Which models a run uses (DESIGN §10): the nominal machine's unless --model-dir names others, said in the bag
metadata of both engines; models identified on a varied machine live under their own key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compensator_node.model_store import model_dir_for
from compensator_node.registry import models_metadata
from compensator_node.statespace import StateSpaceModel, model_stem, save_model
from compensator_node.strategy import StrategySettings
from compensator_node.synthetic import two_mass_drive
from hybridpos import engine
from hybridpos.config import PROGRAM_DIR, MachineConfig, load_config
from hybridpos.contract import AXES

VARIED = {"plant_actual": {"bridge": {"horizontal": {"frequency_hz": 22.62}}}}


def _store(directory: Path, config: MachineConfig) -> None:
    """A stable stand-in model for every axis, labelled as identified on `config`'s simulated machine."""
    T = config.timing.control_period_s
    base = two_mass_drive(period_s=T).model
    meta = {"output_means": [0.0, 0.0, 0.0], "input_mean": [0.0, 0.0], "signal": "acc",
            "plant_config_hash": config.identification_hash(), "nominal_config_hash": config.config_hash()}
    for axis in AXES:
        model = StateSpaceModel(base.A, np.hstack([base.B * 1e-3, base.B * 1e-3]), base.C, np.zeros((3, 2)), T,
                                ("a_cmd", "v_cmd"), ("lin", "acc", "err"), {**meta, "axis": axis})
        save_model(model, directory, model_stem(axis, "acc"))


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("HYBRIDPOS_CACHE", str(tmp_path / "cache"))
    return tmp_path


def test_a_varied_machine_has_its_own_model_directory_and_the_controller_the_nominal_one(cache: Path) -> None:
    nominal, varied = load_config(), load_config(overrides=VARIED)
    assert model_dir_for(varied, None) != model_dir_for(nominal, None)
    assert model_dir_for(varied.controller_view(), None) == model_dir_for(nominal, None)


def test_a_run_on_the_varied_machine_uses_the_nominal_models_unless_model_dir_says_otherwise(cache: Path) -> None:
    nominal, varied = load_config(), load_config(overrides=VARIED)
    _store(model_dir_for(nominal, None), nominal)
    _store(cache / "calibrated", varied)
    program = PROGRAM_DIR / "corner_r5.ngc"
    default = engine.run(program, StrategySettings("kalman_acc"), varied).recording.metadata
    assert default["models_plant_config_hash"] == nominal.config_hash()
    assert default["models_dir"] == str(model_dir_for(nominal, None))
    chosen = StrategySettings("kalman_acc", model_dir=str(cache / "calibrated"))
    metadata = engine.run(program, chosen, varied).recording.metadata
    assert metadata["models_plant_config_hash"] == varied.identification_hash() != nominal.config_hash()
    assert metadata["models_dir"] == str(cache / "calibrated")
    assert models_metadata(chosen, varied.controller_view()) == {k: metadata[k] for k in ("models_dir",
                                                                                         "models_plant_config_hash")}


def test_a_strategy_without_models_says_nothing_about_models() -> None:
    assert models_metadata(StrategySettings("frequency_split"), load_config()) == {}


@pytest.mark.slow
def test_identify_with_a_scenario_measures_the_actual_machine_under_its_own_key(cache: Path) -> None:
    """Slow (one axis identified, ≈ 30 s): `identify --scenario` with plant_actual."""
    import yaml

    from hybridpos.cli import main

    scenario = cache / "varied.yaml"
    scenario.write_text(yaml.safe_dump(VARIED))
    assert main(["identify", "--axis", "x", "--signal", "acc", "--scenario", str(scenario)]) == 0
    nominal, varied = load_config(), load_config(overrides=VARIED)
    meta = yaml.safe_load((model_dir_for(varied, None) / "axis_x_acc.yaml").read_text())
    assert meta["plant_config_hash"] == varied.identification_hash()
    assert meta["nominal_config_hash"] == nominal.config_hash()
    assert not model_dir_for(nominal, None).exists()
