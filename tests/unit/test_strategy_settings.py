"""One validated StrategySettings: the same value is accepted or refused everywhere with the same message."""

from __future__ import annotations

from pathlib import Path

import pytest

from compensator_node.registry import STRATEGY_NAMES, make_strategy, validate
from compensator_node.strategy import SETTING_SPECS, SettingsError, StrategySettings, check_setting
from hybridpos.cli import main
from hybridpos.config import load_config
from hybridpos.errors import BadInputError
from hybridpos.sweep_spec import expand_cases, load_spec

CONFIG = load_config()
PROGRAM = "ros2_ws/programs/corner_r5.ngc"
BAD_CUTOFFS = {0.005: "out of range [0.01, ∞] Hz", 500.0: "out of range [0.01, 500) Hz",
               1e9: "out of range [0.01, 500) Hz", float("inf"): "is not a finite number",
               float("nan"): "is not a finite number"}


@pytest.mark.parametrize("value", list(BAD_CUTOFFS))
def test_a_bad_cutoff_is_refused_by_the_model_with_its_range(value: float) -> None:
    with pytest.raises(SettingsError, match="'cutoff_frequency_hz'") as err:
        validate(StrategySettings("frequency_split", cutoff_frequency_hz=value), CONFIG)
    assert BAD_CUTOFFS[value] in str(err.value)


def test_the_nyquist_bound_follows_the_control_period() -> None:
    fast = load_config(overrides={"timing": {"control_period_s": 0.0005}})
    validate(StrategySettings("frequency_split", cutoff_frequency_hz=900.0), fast)
    with pytest.raises(SettingsError, match=r"\[0.01, 500\) Hz"):
        validate(StrategySettings("frequency_split", cutoff_frequency_hz=900.0), CONFIG)


@pytest.mark.parametrize("engine", ["batch", "ros"])
def test_both_engines_refuse_a_bad_cutoff_before_any_node_starts(engine: str, capsys: pytest.CaptureFixture[str],
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("hybridpos.launcher.Graph.run", lambda *a, **k: pytest.fail("the graph was started"))
    code = main(["run", PROGRAM, "--strategy", "frequency_split", "--cutoff-frequency-hz", "0.005",
                 "--engine", engine, "--no-bag"])
    err = capsys.readouterr().err
    assert code == 2 and "'cutoff_frequency_hz' = 0.005 is out of range [0.01, ∞] Hz" in err
    assert "Traceback" not in err


def test_the_sweep_spec_refuses_with_the_same_message(tmp_path: Path) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text("parameters:\n  strategy: [frequency_split]\n  cutoff_frequency_hz: [0.005]\n")
    with pytest.raises(BadInputError, match=r"'cutoff_frequency_hz' = 0.005 is out of range \[0.01, ∞\] Hz"):
        expand_cases(load_spec(spec))
    spec.write_text("parameters:\n  strategy: [frequency_split]\n  cutoff_frequency_hz: [600]\n")
    with pytest.raises(BadInputError, match=r"\[0.01, 500\) Hz"):
        expand_cases(load_spec(spec))


def test_the_batch_engine_refuses_what_the_node_refuses() -> None:
    with pytest.raises(SettingsError, match=r"\[0.01, 500\) Hz"):
        make_strategy(StrategySettings("frequency_split", cutoff_frequency_hz=750.0), CONFIG)


@pytest.mark.parametrize(("name", "value", "message"), [
    ("filter_order", 3, "'filter_order' = 3 is out of range [1, 2]"),
    ("filter_order", 1.0, "'filter_order' must be an integer, got 1.0"),
    ("max_hold_cycles", -1, "'max_hold_cycles' = -1 is out of range [0, 1000]"),
    ("scanner_precompensation", 1, "'scanner_precompensation' must be true or false, got 1"),
    ("schedule_mode", "nearest", "'schedule_mode' = 'nearest' is not one of blend, switch"),
])
def test_every_setting_is_checked_against_its_spec(name: str, value: object, message: str) -> None:
    with pytest.raises(SettingsError) as err:
        check_setting(name, value)
    assert str(err.value) == message


def test_an_integer_is_a_valid_float_setting() -> None:
    assert StrategySettings("frequency_split", cutoff_frequency_hz=5).cutoff_frequency_hz == 5.0
    assert isinstance(StrategySettings(cutoff_frequency_hz=5).cutoff_frequency_hz, float)


def test_an_unknown_strategy_names_the_known_ones() -> None:
    with pytest.raises(SettingsError, match="'strategy' = 'magic' is not one of none, frequency_split"):
        validate(StrategySettings("magic"), CONFIG)
    assert set(STRATEGY_NAMES) >= {"none", "frequency_split", "kalman_acc", "kalman_current"}
    assert set(SETTING_SPECS) == {"strategy", "filter_order", "cutoff_frequency_hz", "model_dir", "max_hold_cycles",
                                  "scanner_precompensation", "schedule_mode", "timing_file", "schedule_y_m",
                                  "adaptive_range_percent", "adaptive_step_percent", "adaptive_memory_s",
                                  "kalman_acc_input_std_m_s2", "kalman_acc_force_step_std_m",
                                  "kalman_acc_bias_step_std_m_s2", "kalman_current_input_std_m_s2",
                                  "kalman_current_force_step_std_m", "kalman_current_bias_step_std_a"}
