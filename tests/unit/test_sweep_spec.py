"""Sweep specs: validation with errors naming file and key, grid and random expansion, stable case ids."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from compensator_node.strategy import StrategySettings
from hybridpos.errors import BadInputError
from hybridpos.programs import corner_gcode
from hybridpos.sweep_spec import expand_cases, load_spec

CORNER = {"kind": "corner", "radius_mm": 5, "leg_mm": 10}


def write_spec(tmp_path: Path, data: dict[str, Any], name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def cases_of(tmp_path: Path, data: dict[str, Any]) -> list:
    return expand_cases(load_spec(write_spec(tmp_path, data)))


def test_grid_is_the_product_without_cases_a_parameter_does_not_apply_to(tmp_path: Path) -> None:
    cases = cases_of(tmp_path, {"parameters": {"strategy": ["none", "frequency_split"], "program": [CORNER],
                                               "cutoff_frequency_hz": [1.0, 2.0, 3.0], "filter_order": [1, 2]}})
    assert len(cases) == 1 + 3 * 2
    assert len({c.case_id for c in cases}) == 7
    none = [c for c in cases if c.settings.strategy == "none"]
    assert len(none) == 1 and none[0].parameters["cutoff_frequency_hz"] is None
    split = {(c.settings.cutoff_frequency_hz, c.settings.filter_order) for c in cases if c not in none}
    assert split == {(f, o) for f in (1.0, 2.0, 3.0) for o in (1, 2)}


def test_case_ids_are_stable_and_change_with_what_determines_the_result(tmp_path: Path) -> None:
    base = {"parameters": {"program": [CORNER], "feed_m_min": [15, 21]}}
    ids = [c.case_id for c in cases_of(tmp_path, base)]
    reordered = {"parameters": {"feed_m_min": [15, 21], "program": [CORNER]}}
    assert [c.case_id for c in cases_of(tmp_path, reordered)] == ids
    assert len(set(ids)) == 2
    other_feed = {"parameters": {"program": [CORNER], "feed_m_min": [15, 22]}}
    other_ids = [c.case_id for c in cases_of(tmp_path, other_feed)]
    assert other_ids[0] == ids[0] and other_ids[1] != ids[1]
    scenario = {**base, "scenario": {"timing": {"settle_time_s": 0.1}}}
    assert not set(ids) & {c.case_id for c in cases_of(tmp_path, scenario)}


def test_grid_ranges_are_linear_or_geometric(tmp_path: Path) -> None:
    lin = cases_of(tmp_path, {"parameters": {"strategy": ["frequency_split"], "program": [CORNER],
                                             "cutoff_frequency_hz": {"min": 1, "max": 4, "num": 4}}})
    assert [c.settings.cutoff_frequency_hz for c in lin] == pytest.approx([1, 2, 3, 4], abs=1e-12)
    geo = cases_of(tmp_path, {"parameters": {"program": [CORNER],
                                             "feed_m_min": {"min": 1, "max": 100, "num": 3, "log": True}}})
    assert [c.parameters["feed_m_min"] for c in geo] == pytest.approx([1, 10, 100], rel=1e-12)


def test_a_kalman_tuning_reaches_the_strategies_on_its_signal_only(tmp_path: Path) -> None:
    cases = cases_of(tmp_path, {"parameters": {
        "strategy": ["none", "kalman_acc", "kalman_current_adaptive", "input_shaper_zv"], "program": [CORNER],
        "kalman_acc_input_std_m_s2": {"min": 1e-4, "max": 1e-2, "num": 3, "log": True}}})
    acc = sorted(c.settings.kalman_acc_input_std_m_s2 for c in cases if c.settings.strategy == "kalman_acc")
    assert acc == pytest.approx([1e-4, 1e-3, 1e-2], rel=1e-12)
    others = [c for c in cases if c.settings.strategy != "kalman_acc"]
    assert len(others) == 3 and all(c.parameters["kalman_acc_input_std_m_s2"] is None for c in others)
    current = next(c for c in cases if c.settings.strategy == "kalman_current_adaptive")
    assert current.parameters["kalman_current_input_std_m_s2"] == StrategySettings.kalman_current_input_std_m_s2


def test_random_search_is_seeded_and_stays_in_its_ranges(tmp_path: Path) -> None:
    data = {"search": "random", "samples": 30, "random_seed": 7,
            "parameters": {"strategy": ["frequency_split"], "program": [CORNER],
                           "cutoff_frequency_hz": {"min": 1, "max": 10, "log": True},
                           "seed": {"min": 1, "max": 1000, "integer": True}, "filter_order": [1, 2]}}
    cases = cases_of(tmp_path, data)
    assert len(cases) == 30
    assert all(1.0 <= c.settings.cutoff_frequency_hz <= 10.0 for c in cases)
    assert all(isinstance(c.config.sensors.seed, int) and 1 <= c.config.sensors.seed <= 1000 for c in cases)
    assert {c.settings.filter_order for c in cases} == {1, 2}
    below_3 = sum(c.settings.cutoff_frequency_hz < 10 ** 0.5 for c in cases)  # log-uniform: half below √10
    assert 8 <= below_3 <= 22
    assert [c.case_id for c in cases_of(tmp_path, data)] == [c.case_id for c in cases]
    assert {c.case_id for c in cases_of(tmp_path, {**data, "random_seed": 8})}.isdisjoint(c.case_id for c in cases)


def test_noise_off_makes_the_seed_irrelevant(tmp_path: Path) -> None:
    cases = cases_of(tmp_path, {"parameters": {"program": [CORNER], "noise_enabled": [False, True],
                                               "seed": [1, 2]}})
    assert [(c.parameters["noise_enabled"], c.parameters["seed"]) for c in cases] == [(False, None), (True, 1),
                                                                                       (True, 2)]
    assert [(c.config.sensors.noise_enabled, c.config.sensors.seed) for c in cases][1:] == [(True, 1), (True, 2)]
    assert cases[0].config.sensors.noise_enabled is False


def test_config_parameters_and_placement_reach_the_case(tmp_path: Path) -> None:
    cases = cases_of(tmp_path, {"parameters": {"program": [CORNER], "at_mm": [[0, -300]],
                                               "config.plant.bridge.horizontal.frequency_hz": [15.0, 20.0]}})
    assert [c.config.plant.bridge.horizontal.frequency_hz for c in cases] == [15.0, 20.0]
    assert [c.parameters["config.plant.bridge.horizontal.frequency_hz"] for c in cases] == [15.0, 20.0]
    assert cases[0].program_text == corner_gcode(5.0, 21.0, (0.0, -300.0), 10.0)
    assert cases[0].config.config_hash() != cases[1].config.config_hash()


def test_file_program_is_read_relative_to_the_spec(tmp_path: Path) -> None:
    (tmp_path / "progs").mkdir()
    (tmp_path / "progs" / "c.ngc").write_text(corner_gcode(5.0, 18.0, leg_mm=10.0))
    cases = cases_of(tmp_path, {"parameters": {"program": [{"kind": "file", "path": "progs/c.ngc"}],
                                               "feed_m_min": [15, 21]}})
    assert len(cases) == 1  # feed does not apply to a file
    assert cases[0].parameters["program"] == "file:c.ngc" and cases[0].parameters["feed_m_min"] is None
    assert cases[0].program_text == corner_gcode(5.0, 18.0, leg_mm=10.0)


@pytest.mark.parametrize(("data", "message"), [
    ({"parameter": {}}, "unknown key 'parameter'"),
    ({"parameters": {"speed": [1]}}, "unknown parameter parameters.speed"),
    ({"parameters": {"strategy": ["fast"]}}, "'parameters.strategy[0]' = 'fast' is not a strategy"),
    ({"parameters": {"feed_m_min": [21, -1]}}, "'parameters.feed_m_min[1]' = -1 is out of range (0, inf] m/min"),
    ({"parameters": {"filter_order": [3]}}, "'parameters.filter_order[0]': 'filter_order' = 3 is out of range [1, 2]"),
    ({"parameters": {"feed_m_min": []}}, "'parameters.feed_m_min' must be a non-empty list or a range"),
    ({"parameters": {"kalman_acc_force_step_std_m": [1.0]}},
     "'kalman_acc_force_step_std_m' = 1.0 is out of range [1e-12, 0.001] m"),
    ({"parameters": {"cutoff_frequency_hz": {"min": 1, "max": 2}}},
     "'parameters.cutoff_frequency_hz': a range for grid search needs 'num'"),
    ({"parameters": {"strategy": {"min": 1, "max": 2, "num": 2}}},
     "'parameters.strategy' must be a non-empty list, got {"),
    ({"search": "random", "parameters": {}}, "random search needs 'samples'"),
    ({"search": "random", "samples": 3, "parameters": {"feed_m_min": {"min": 1, "max": 2, "num": 2}}},
     "unknown key 'num' in a range for random search"),
    ({"parameters": {"seed": {"min": 1, "max": 9, "num": 2}}}, "'parameters.seed.min' must be an integer, got 1.0"),
    ({"parameters": {"program": [{"kind": "corner", "radius_mm": 20, "leg_mm": 10}]}},
     "'parameters.program[0]': radius_mm = 20 must be below leg_mm = 10"),
    ({"parameters": {"program": [{"kind": "file", "path": "missing.ngc"}]}},
     "'parameters.program[0].path': cannot read"),
    ({"parameters": {"program": ["square"]}}, "'parameters.program[0]' = 'square' must be mousehole"),
    ({"parameters": {"config.timing.settle_time_s": [100.0]}}, "'timing.settle_time_s' = 100.0 is out of range"),
    ({"parameters": {"config.plant.nope": [1]}}, "unknown key 'plant.nope'"),
    ({"scenario": {"timing": {"mode": "fast"}}}, "'timing.mode' = 'fast' is not one of"),
    ({"parameters": {"feed_m_min": {"min": 5, "max": 1, "num": 2}}},
     "'parameters.feed_m_min': needs min <= max, got 5, 1"),
    ({"parameters": {"feed_m_min": {"min": 0, "max": 1, "num": 2, "log": True}}},
     "'parameters.feed_m_min': needs min <= max and min > 0 (log), got 0, 1"),
    ({"parameters": {"feed_m_min": {"min": 0, "max": 1, "num": 2}}},
     "'parameters.feed_m_min.min' = 0.0 is out of range (0, inf] m/min"),
    ({"samples": 3}, "'samples' and 'random_seed' are for search: random"),
    ({"random_seed": 3}, "'samples' and 'random_seed' are for search: random"),
    ({"search": "best"}, "'search' = 'best' is not one of grid, random"),
    ({"parameters": {"program": [{"kind": "corner", "leg_mm": 10}]}},
     "'parameters.program[0]': a corner needs 'radius_mm'"),
    ({"parameters": {"program": [{"kind": "corner", "radius_mm": 2, "r": 1}]}},
     "unknown key 'parameters.program[0].r' for a corner (allowed: kind, radius_mm, leg_mm)"),
    ({"bags": 3}, "'bags' = 3 must be true, false or a mapping"),
    ({"bags": {"speed": [1]}}, "'bags.speed': unknown parameter"),
])
def test_bad_specs_are_refused_naming_file_and_key(tmp_path: Path, data: dict[str, Any], message: str) -> None:
    path = write_spec(tmp_path, data)
    with pytest.raises(BadInputError) as err:
        expand_cases(load_spec(path))
    assert str(path) in str(err.value)
    assert message in str(err.value)
    assert err.value.exit_code == 2


def test_shipped_example_spec_expands() -> None:
    from hybridpos.config import CONFIG_DIR

    cases = expand_cases(load_spec(CONFIG_DIR / "sweeps" / "example.yaml"))
    assert len(cases) == 8
    assert {c.parameters["program"] for c in cases} == {"mousehole", "corner_r5"}
