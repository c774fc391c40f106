"""`hybridpos study robustness`: shared plant runs equal live ones, the machines are the scenario keys, a reduced
study writes its figures and report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compensator_node.strategy import StrategySettings
from hybridpos import engine
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.scoring import score_recording
from hybridpos.study.cases import Case
from hybridpos.study.robustness import POINTS, Variation, cut_window_s, study_robustness, variations, with_scenario
from hybridpos.study.runner import run_case, run_on_one_plant
from hybridpos.study.shared_plant import CommandDiffers, PlaybackPlant, RecordingPlant
from sim_node.plant import Plant

PROGRAM = PROGRAM_DIR / "corner_r5.ngc"


def test_a_replayed_plant_gives_the_live_run_bit_for_bit_and_refuses_another_command() -> None:
    config = load_config(overrides={"plant_actual": {"bridge": {"horizontal": {"frequency_hz": 22.6}}}})
    recorded = RecordingPlant(Plant(config))
    live = engine.run(PROGRAM, StrategySettings("none"), config, plant=recorded).recording
    again = engine.run(PROGRAM, StrategySettings("none"), config, plant=PlaybackPlant(recorded)).recording
    np.testing.assert_array_equal(live.tcp_actual.points_m, again.tcp_actual.points_m)
    np.testing.assert_array_equal(live.specific_force.values, again.specific_force.values)
    assert live.frames is not None and again.frames is not None  # the robot frames from the recorded states
    np.testing.assert_array_equal(live.frames.translations_m, again.frames.translations_m)
    np.testing.assert_array_equal(live.frames.rotations_xyzw, again.frames.rotations_xyzw)
    assert score_recording(live).to_dict() == score_recording(again).to_dict()
    with pytest.raises(CommandDiffers, match="cycle 0: the axis command differs"):
        engine.run(PROGRAM, StrategySettings("frequency_split"), config, plant=PlaybackPlant(recorded))


def test_a_group_runs_a_path_shaping_strategy_live_with_the_same_result() -> None:
    config = load_config()
    cases = [Case("t", "corner", s, radius_mm=5.0) for s in ("none", "frequency_split")]
    shared = run_on_one_plant(cases, config)
    assert shared[1].max_m == run_case(cases[1], config).max_m  # replay refused, run live: the same run
    assert shared[1].path_deviation_m > 100e-6 > shared[0].path_deviation_m  # the split's axes cut the corner


def test_the_machines_are_scenario_keys_over_the_nominal_one() -> None:
    config = load_config()
    labels = [v.label for v in variations()]
    assert len(labels) == len(set(labels)) == sum(len([p for p in v if p]) for v in POINTS.values()) + 1
    f0 = config.plant.bridge.horizontal.frequency_hz
    low = with_scenario(config, Variation("first_mode", -3).scenario(config, (0.3, 0.9)))
    assert low.actual_plant().bridge.horizontal.frequency_hz == pytest.approx(0.97 * f0)
    assert low.controller_view().to_yaml() == config.to_yaml()
    ramp = with_scenario(config, Variation("ramp", -3).scenario(config, (0.3, 0.9)))
    assert ramp.plant_at(0.3).bridge.horizontal.frequency_hz == f0
    assert ramp.plant_at(0.9).bridge.horizontal.frequency_hz == pytest.approx(0.97 * f0)
    assert cut_window_s(Case("t", "mousehole", "none"), config) == (0.285, 0.865)  # issue 12: 0.28 → 0.87 s


def test_a_reduced_study_writes_a_png_per_parameter_and_the_table(tmp_path: Path) -> None:
    study = study_robustness(tmp_path, load_config(), jobs=2, show_progress=False, strategies=("none",),
                             machines=[Variation("", 0)], log=lambda _: None)
    assert sorted(p.name for p in study.files or []) == sorted(
        [f"robustness_{p}.png" for p in POINTS] + ["report.md", "results.json"])
    report = (tmp_path / "report.md").read_text()
    nominal = study.results[Case("robustness", "mousehole", "none", variation="nominal").key]
    assert 2000e-6 < nominal.max_m < 3000e-6  # the uncompensated mousehole (2.47 mm measured)
    assert f"| mousehole 21 m/min | damping | 0 | {nominal.max_m * 1e6:.1f} |" in report  # 0 = the nominal machine
    assert "| corner r = 5 mm, 21 m/min | friction | 30 | — |" in report  # not run here
