"""The typed configuration loader refuses what is wrong, naming file, key, value and range."""

from pathlib import Path

import pytest

from hybridpos.config import DEFAULT_CONFIG, load_config, load_scenario
from hybridpos.errors import ConfigError


def test_reference_machine_loads() -> None:
    config = load_config()
    assert config.timing.control_period_ns == 1_000_000
    assert config.timing.physics_steps_per_cycle == 10
    assert config.scanner.field_half_width_m == (0.02, 0.02, 0.005)
    assert len(config.config_hash()) == 16


def _scenario(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    return path


def test_unknown_key_is_refused_with_its_name(tmp_path: Path) -> None:
    path = _scenario(tmp_path, "timing:\n  control_period: 0.001\n")
    with pytest.raises(ConfigError, match=r"scenario.yaml: unknown key 'timing.control_period' \(allowed: "):
        load_scenario(path)


def test_out_of_range_value_is_refused_with_the_range(tmp_path: Path) -> None:
    path = _scenario(tmp_path, "timing:\n  control_period_s: 0.5\n")
    with pytest.raises(ConfigError, match=r"'timing.control_period_s' = 0.5 is out of range \[0.0001, 0.01\] s"):
        load_scenario(path)


def test_wrong_type_and_bad_choice_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="'sensors.noise_enabled' must be true or false"):
        load_scenario(_scenario(tmp_path, "sensors:\n  noise_enabled: 1\n"))
    with pytest.raises(ConfigError, match="'timing.mode' = 'fast' is not one of lockstep, realtime"):
        load_scenario(_scenario(tmp_path, "timing:\n  mode: fast\n"))
    with pytest.raises(ConfigError, match=r"'scanner.field_half_width_m' must be a list of 3 numbers"):
        load_scenario(_scenario(tmp_path, "scanner:\n  field_half_width_m: [0.02, 0.02]\n"))


def test_periods_must_divide_the_control_period(tmp_path: Path) -> None:
    path = _scenario(tmp_path, "timing:\n  physics_period_s: 0.0003\n")
    with pytest.raises(ConfigError, match="'timing.physics_period_s' = 0.0003 must divide"):
        load_scenario(path)


def test_scenario_override_is_applied(tmp_path: Path) -> None:
    config = load_scenario(_scenario(tmp_path, "sensors:\n  noise_enabled: false\n"))
    assert config.sensors.noise_enabled is False
    assert config.timing == load_config(DEFAULT_CONFIG).timing


def test_unreadable_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nope.yaml: cannot read configuration"):
        load_config(tmp_path / "nope.yaml")
