"""Scenario keys plant_actual, plant_drift, faults (DESIGN §10): validated like every key, seen by the machine only."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from compensator_node.strategy import StrategySettings
from hybridpos import contract, engine
from hybridpos.cli import main
from hybridpos.config import (
    DEFAULT_CONFIG,
    PROGRAM_DIR,
    config_from_dict,
    load_config,
    load_scenario,
    node_config,
    parse_yaml,
)
from hybridpos.errors import ConfigError
from hybridpos.rosengine import write_node_configs
from hybridpos.sweep_spec import expand_cases, load_spec
from sim_node.plant import Plant

VARIED = {"plant_actual": {"bridge": {"horizontal": {"frequency_hz": 22.62}}, "z_slide": {"mass_kg": 60.0}}}
RAMP = {"key": "bridge.horizontal.frequency_hz", "to": 22.0, "from_s": 0.28, "to_s": 0.87}
STUCK = {"signal": "accelerometer", "axis": "x", "kind": "stuck", "start_s": 0.5}
SCENARIO = {**VARIED, "plant_drift": [RAMP],
            "faults": [STUCK, {"signal": "linear_scale", "axis": "y", "kind": "delay", "value": 0.003,
                               "start_s": 0.1, "duration_s": 0.2}]}


def test_reference_machine_has_no_scenario_keys_and_keeps_its_hash() -> None:
    config = load_config()
    assert config.plant_actual is None and config.plant_drift == () and config.faults == ()
    assert config.actual_plant() is config.plant
    assert not {"plant_actual", "plant_drift", "faults"} & set(config.to_dict())
    assert config.identification_hash() == config.config_hash()
    assert config.controller_view().to_yaml() == config.to_yaml()


def test_controller_view_is_byte_identical_with_and_without_the_keys() -> None:
    nominal, varied = load_config(), load_config(overrides=SCENARIO)
    assert varied.controller_view().to_yaml() == nominal.to_yaml()
    assert varied.config_hash() == nominal.config_hash()
    assert varied.identification_hash() != nominal.identification_hash()
    assert varied.plant == nominal.plant
    actual = varied.actual_plant()
    assert actual.bridge.horizontal.frequency_hz == 22.62 and actual.z_slide.mass_kg == 60.0
    assert actual.bridge.vertical == nominal.plant.bridge.vertical
    for node in contract.NODES:
        expected = varied if node in (contract.SIM, contract.SCANNER) else varied.controller_view()
        assert node_config(varied, node) == expected


def test_resolved_yaml_round_trips_and_names_only_what_differs() -> None:
    varied = load_config(overrides=SCENARIO)
    data = yaml.safe_load(varied.to_yaml())
    assert data["plant_actual"] == VARIED["plant_actual"]
    assert data["faults"][0] == STUCK  # no value, no duration: a stuck fault to the end
    assert config_from_dict(parse_yaml(varied.to_yaml())) == varied
    same = load_config(overrides={"plant_actual": {"z_slide": {"mass_kg": 50.0}}})  # the nominal value
    assert same.plant_actual is None and same.to_yaml() == load_config().to_yaml()


def test_the_machine_file_may_carry_the_keys_and_a_scenario_overrides_them(tmp_path: Path) -> None:
    machine = tmp_path / "machine.yaml"
    machine.write_text(DEFAULT_CONFIG.read_text() + yaml.safe_dump(SCENARIO))
    config = load_config(machine, overrides={"plant_actual": {"z_slide": {"mass_kg": 55.0}}, "faults": []})
    assert config.actual_plant().z_slide.mass_kg == 55.0
    assert config.actual_plant().bridge.horizontal.frequency_hz == 22.62  # merged, nested
    assert config.faults == () and len(config.plant_drift) == 1


def test_node_config_files_differ_only_for_the_machine(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    nominal = write_node_configs(load_config(), tmp_path / "a")
    varied = write_node_configs(load_config(overrides=SCENARIO), tmp_path / "b")
    for node in (contract.TRAJECTORY, contract.COMPENSATOR):
        assert varied[node].read_bytes() == nominal[node].read_bytes()
    for node in (contract.SIM, contract.SCANNER):
        assert varied[node].read_bytes() != nominal[node].read_bytes()
        assert load_config(varied[node]) == load_config(overrides=SCENARIO)


def test_plant_drift_ramps_linearly_from_the_actual_value() -> None:
    later = {"key": "bridge.horizontal.frequency_hz", "to": 23.0, "from_s": 1.0, "to_s": 2.0}
    config = load_config(overrides={**VARIED, "plant_drift": [later, RAMP]})
    key = RAMP["key"]
    assert config.plant_drift_value(key, 0.0) == 22.62
    assert config.plant_drift_value(key, 0.28) == 22.62
    assert config.plant_drift_value(key, 0.575) == pytest.approx((22.62 + 22.0) / 2, abs=1e-12)
    assert config.plant_drift_value(key, 0.9) == 22.0
    assert config.plant_drift_value(key, 1.5) == pytest.approx(22.5, abs=1e-12)
    assert config.plant_drift_value(key, 5.0) == 23.0
    assert config.plant_at(0.575).bridge.horizontal.frequency_hz == config.plant_drift_value(key, 0.575)
    assert config.plant_at(0.575).z_slide.mass_kg == 60.0
    assert config.plant_drift_value("z_slide.mass_kg", 1.0) == 60.0  # not drifting


def _refused(overrides: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config(overrides=overrides, overrides_source="scenario.yaml")
    assert message in str(err.value)
    assert err.value.exit_code == 2


@pytest.mark.parametrize(("overrides", "message"), [
    ({"plant_actual": {"bridge": {"nope": 1.0}}}, "scenario.yaml: unknown key 'plant_actual.bridge.nope' (allowed: "),
    ({"plant_actual": {"z_slide": {"mass_kg": -1.0}}},
     "'plant_actual.z_slide.mass_kg' = -1.0 is out of range [0.1, 100000] kg"),
    ({"plant_actual": {"structure": "soft"}}, "'plant_actual.structure' = 'soft' is not one of flexible, rigid"),
    ({"plant_actual": {"bridge": {"vertical": {"modal_mass_kg": 200.0}}}},
     "'plant_actual.bridge.vertical.modal_mass_kg' = 200 must be below 'plant_actual.bridge.horizontal"),
    ({"plant_actual": {"guides": {"z_slide_x": {"stiffness_n_m": 5e9}}}},
     "too long for the Y slide along x"),
    ({"plant_actual": 3}, "'plant_actual' must be a mapping"),
])
def test_bad_plant_actual_is_refused_naming_key_and_range(overrides: dict[str, Any], message: str) -> None:
    _refused(overrides, message)


@pytest.mark.parametrize(("ramp", "message"), [
    ({**RAMP, "until_s": 1.0}, "unknown key 'plant_drift[0].until_s' (allowed: key, to, from_s, to_s)"),
    ({k: v for k, v in RAMP.items() if k != "to"}, "missing key 'plant_drift[0].to'"),
    ({**RAMP, "key": "bridge.horizontal.nope"}, "'plant_drift[0].key' = 'bridge.horizontal.nope' is not a numeric key"),
    ({**RAMP, "key": "structure"}, "'plant_drift[0].key' = 'structure' is not a numeric key"),
    ({**RAMP, "key": "bridge"}, "'plant_drift[0].key' = 'bridge' is not a numeric key"),
    ({**RAMP, "to": 5000.0}, "'plant_drift[0].to' = 5000.0 is out of range [0.5, 1000] Hz"),
    ({**RAMP, "to": "low"}, "'plant_drift[0].to' must be a number"),
    ({**RAMP, "from_s": -1.0}, "'plant_drift[0].from_s' = -1.0 is out of range [0, inf] s"),
    ({**RAMP, "from_s": 1.0, "to_s": 1.0}, "'plant_drift[0].from_s' = 1.0 must be below 'plant_drift[0].to_s' = 1.0"),
    ({"key": "bridge.vertical.modal_mass_kg", "to": 200.0, "from_s": 0.0, "to_s": 1.0},
     "under 'plant_drift' at t = 1 s: 'plant.bridge.vertical.modal_mass_kg' = 200 must be below"),
])
def test_bad_plant_drift_is_refused_naming_key_and_range(ramp: dict[str, Any], message: str) -> None:
    _refused({"plant_drift": [ramp]}, message)


def test_overlapping_ramps_of_one_key_and_a_non_list_are_refused() -> None:
    _refused({"plant_drift": [RAMP, {**RAMP, "from_s": 0.5, "to_s": 1.0}]},
             "'plant_drift[1]' ramps 'bridge.horizontal.frequency_hz' over [0.5, 1] s, overlapping")
    _refused({"plant_drift": RAMP}, "'plant_drift' must be a list")


@pytest.mark.parametrize(("fault", "message"), [
    ({**STUCK, "signal": "gyro"}, "'faults[0].signal' = 'gyro' is not one of linear_scale, accelerometer, "
                                  "drive_current, scanner"),
    ({**STUCK, "axis": "w"}, "'faults[0].axis' = 'w' is not one of x, y, z"),
    ({**STUCK, "kind": "noise"}, "'faults[0].kind' = 'noise' is not one of nan, stuck, bias"),
    ({**STUCK, "when_s": 1.0}, "unknown key 'faults[0].when_s' (allowed: signal, axis, kind, value, start_s, "
                               "duration_s)"),
    ({k: v for k, v in STUCK.items() if k != "start_s"}, "missing key 'faults[0].start_s'"),
    ({**STUCK, "start_s": -0.1}, "'faults[0].start_s' = -0.1 is out of range [0, inf] s"),
    ({**STUCK, "kind": "bias"}, "missing key 'faults[0].value' (a bias fault needs one"),
    ({**STUCK, "value": 1.0}, "'faults[0].value' = 1.0: a stuck fault takes no value"),
    ({**STUCK, "kind": "nan", "value": 1.0}, "a nan fault takes no value"),
    ({**STUCK, "kind": "gain", "value": float("inf")}, "'faults[0].value' = inf is not a finite number"),
    ({**STUCK, "signal": "scanner", "kind": "bias", "value": 1e-3}, "a scanner fault is 'stuck'"),
    ({**STUCK, "kind": "delay", "value": 0.0015}, "'faults[0].value' = 0.0015 must be a whole number of control "
                                                  "periods (0.001 s)"),
    ({**STUCK, "kind": "delay", "value": -0.001}, "'faults[0].value' = -0.001 is out of range [0, 1] s"),
    ({**STUCK, "kind": "spike", "value": 50.0, "duration_s": 0.1}, "a spike is one sample"),
    ({**STUCK, "duration_s": 0.0}, "'faults[0].duration_s' = 0.0 must be > 0 s"),
    ("stuck", "'faults[0]' must be a mapping"),
])
def test_bad_faults_are_refused_naming_key_and_range(fault: Any, message: str) -> None:
    _refused({"faults": [fault]}, message)


def test_every_fault_kind_with_what_it_needs_is_accepted() -> None:
    faults = [{**STUCK, "kind": k, **({"value": 0.002} if k != "nan" and k != "stuck" else {})}
              for k in ("nan", "stuck", "bias", "drift", "spike", "gain", "delay")]
    faults.append({**STUCK, "signal": "scanner", "axis": "z", "duration_s": 0.1})
    config = load_config(overrides={"faults": faults})
    assert [f.kind for f in config.faults] == ["nan", "stuck", "bias", "drift", "spike", "gain", "delay", "stuck"]
    assert config.faults[6].value == 0.002 and config.faults[0].value is None
    assert config.faults[7].duration_s == 0.1 and config.faults[0].duration_s is None


def test_a_bad_scenario_key_on_the_command_line_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = tmp_path / "bad.yaml"
    scenario.write_text("faults:\n  - {signal: accelerometer, axis: x, kind: bias, start_s: 0.5}\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: missing key 'faults\[0\].value'"):
        load_scenario(scenario)
    code = main(["run", str(PROGRAM_DIR / "corner_r5.ngc"), "--no-bag", "--engine", "batch",
                 "--scenario", str(scenario)])
    err = capsys.readouterr().err
    assert code == 2 and "missing key 'faults[0].value'" in err and "Traceback" not in err


def test_plant_is_built_from_the_actual_machine() -> None:
    varied = load_config(overrides=VARIED)
    assert Plant(varied).gantry.plant == varied.actual_plant()
    assert Plant(load_config()).gantry.plant == varied.plant


def test_batch_engine_runs_the_actual_plant_under_the_nominal_controller(monkeypatch: pytest.MonkeyPatch) -> None:
    seen = []

    def spy(settings: StrategySettings, config: Any) -> Any:
        seen.append(config)
        return make_strategy(settings, config)

    make_strategy = engine.make_strategy
    monkeypatch.setattr(engine, "make_strategy", spy)
    program, settings = PROGRAM_DIR / "corner_r5.ngc", StrategySettings("frequency_split")
    nominal, varied = load_config(), load_config(overrides=VARIED)
    a, b = engine.run(program, settings, nominal).recording, engine.run(program, settings, varied).recording
    assert seen[1].to_yaml() == seen[0].to_yaml() == nominal.to_yaml()
    assert seen[1].config_hash() == nominal.config_hash()
    np.testing.assert_array_equal(a.tcp_true.times_ns, b.tcp_true.times_ns)
    assert np.max(np.abs(a.tcp_true.points_m - b.tcp_true.points_m)) > 1e-6  # the machine differs
    np.testing.assert_array_equal(a.setpoint.p1, b.setpoint.p1)  # the planner does not
    assert b.config_yaml == varied.to_yaml()  # the bag holds the whole scenario


def test_sweep_cases_differ_by_their_variation(tmp_path: Path) -> None:
    spec = tmp_path / "spec.yaml"
    corner = {"kind": "corner", "radius_mm": 5, "leg_mm": 10}
    spec.write_text(yaml.safe_dump({"parameters": {
        "program": [corner], "config.plant_actual.bridge.horizontal.frequency_hz": [22.62, 24.0]}}))
    cases = expand_cases(load_spec(spec))
    assert [c.config.actual_plant().bridge.horizontal.frequency_hz for c in cases] == [22.62, 24.0]
    assert len({c.case_id for c in cases}) == 2
    assert {c.config.config_hash() for c in cases} == {load_config().config_hash()}
    spec.write_text(yaml.safe_dump({"scenario": VARIED, "parameters": {"program": [corner]}}))
    plain = tmp_path / "plain.yaml"
    plain.write_text(yaml.safe_dump({"parameters": {"program": [corner]}}))
    assert expand_cases(load_spec(spec))[0].case_id != expand_cases(load_spec(plain))[0].case_id
