"""The typed configuration loader refuses what is wrong, naming file, key, value and range."""

from pathlib import Path

import pytest
from pydantic import ValidationError

from hybridpos.config import DEFAULT_CONFIG, config_from_dict, load_config, load_scenario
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


@pytest.mark.parametrize(("overrides", "message"), [
    ({"contract_version": 2}, "contract_version 2 does not match this software's contract version 1"),
    ({"timing": {"control_period_s": 0.0010000001}},
     "'timing.control_period_s' = 0.0010000001 is not a whole number of nanoseconds"),
    ({"timing": {"scanner_period_s": 0.0003}},
     "'timing.scanner_period_s' = 0.0003 must divide 'timing.control_period_s'"),
    ({"timing": {"physics_period_s": 0.002}}, "'timing.physics_period_s' = 0.002 must divide"),
    ({"travel": {"x_m": [0.5, 1.5]}}, "'travel.x_m' = [0.5, 1.5] must contain the origin (0) with lower < upper"),
    ({"travel": {"z_m": [0.1, -0.1]}}, "'travel.z_m' = [0.1, -0.1] must contain the origin"),
    ({"travel": {"y_m": [-1.0, 1.5]}}, "'travel.y_m' = [-1.0, 1.5] must lie inside the bridge span (-1.2, 1.2) m"),
    ({"travel": {"y_m": [-1.5, 1.5]}}, "'travel.y_m' = [-1.5, 1.5] must lie inside the bridge span"),
    ({"travel": {"y_m": [-1.3, 1.0]}}, "'travel.y_m' = [-1.3, 1.0] must lie inside the bridge span"),
    ({"plant_actual": {"bridge": {"span_m": 2.0}}},
     "'travel.y_m' = [-1.0, 1.0] must lie inside the bridge span (-1, 1) m of 'plant_actual.bridge.span_m'"),
    ({"plant": {"friction": {"y": {"kinetic_n": 700.0}}}},
     "'plant.friction.y.kinetic_n' = 700 must not exceed 'static_n' = 650"),
    ({"plant_actual": {"friction": {"z": {"static_n": 300.0}}}},
     "'plant_actual.friction.z.kinetic_n' = 360.293 must not exceed 'static_n' = 300"),
    ({"plant": {"bridge": {"vertical": {"modal_mass_kg": 150.0}}}},
     "'plant.bridge.vertical.modal_mass_kg' = 150 must be below 'plant.bridge.horizontal.modal_mass_kg' = 150"),
    ({"plant": {"bridge": {"q_min": 0.2}}}, "'plant.bridge.q_min' = 0.2 makes the bridge main body"),
    ({"plant": {"guides": {"gantry_z": {"stiffness_n_m": 1e11}}}},
     "'timing.physics_period_s' = 0.0001 is too long for the bridge along z"),
])
def test_every_cross_field_rule_refuses_naming_the_keys(overrides: dict, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config(overrides=overrides)
    assert message in str(err.value)
    assert err.value.exit_code == 2


def test_the_travel_may_reach_just_inside_the_span() -> None:
    assert load_config(overrides={"travel": {"y_m": [-1.19, 1.19]}}).travel.y_m == (-1.19, 1.19)


@pytest.mark.parametrize(("overrides", "message"), [
    ({"timing": {"control_period_s": "0.001"}}, "'timing.control_period_s' must be a number, got '0.001'"),
    ({"timing": {"control_period_s": True}}, "'timing.control_period_s' must be a number, got True"),
    ({"timing": {"clock_every_cycles": 1.0}}, "'timing.clock_every_cycles' must be an integer, got 1.0"),
    ({"sensors": {"noise_enabled": "yes"}}, "'sensors.noise_enabled' must be true or false, got 'yes'"),
    ({"plant": {"bridge": {"mass_kg": float("nan")}}}, "'plant.bridge.mass_kg' = nan is not a finite number"),
    ({"travel": {"x_m": [-1.0, "a"]}}, "'travel.x_m[1]' must be a number, got 'a'"),
    ({"scanner": {"natural_frequency_hz": [800.0, 800.0, 0.5]}},
     "'scanner.natural_frequency_hz[2]' = 0.5 is out of range [1, 100000] Hz"),
    ({"timing": 3}, "'timing' must be a mapping, got 3"),
    ({"nope": 1}, "unknown key 'nope' (allowed: contract_version, timing, travel, path_limits, scanner, plant, "
                  "sensors, kerf, plant_actual, plant_drift, faults)"),
])
def test_types_are_strict(overrides: dict, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config(overrides=overrides)
    assert message in str(err.value)


def test_missing_key_and_immutability(tmp_path: Path) -> None:
    data = load_config().to_dict()
    del data["timing"]["mode"]
    with pytest.raises(ConfigError, match="<config>: missing key 'timing.mode'"):
        config_from_dict(data)
    config = load_config()
    with pytest.raises(ValidationError, match="frozen"):
        config.timing.control_period_s = 0.002  # type: ignore[misc]
    assert config_from_dict(config.to_dict()) == config and hash(config) == hash(load_config())
