"""Running sweeps: one row per case with the engine's score, failing cases recorded, resume, Ctrl-C."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml

from hybridpos import engine
from hybridpos.cli import main
from hybridpos.scoring import score_recording
from hybridpos.sweep import run_sweep
from hybridpos.sweep_spec import expand_cases, load_spec
from hybridpos.sweep_store import ResultStore
from trajectory_node.gcode import parse_program

# a corner with 10 mm legs: ~250 cycles, ~0.3 s per batch run
CORNER = {"kind": "corner", "radius_mm": 5, "leg_mm": 10}
THREE_CASES = {"parameters": {"strategy": ["none", "frequency_split"], "program": [CORNER],
                              "cutoff_frequency_hz": [3.0, 5.0]}}


def write_spec(tmp_path: Path, data: dict[str, Any], name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def score_columns(frame: pd.DataFrame) -> list[str]:
    return [c for c in frame.columns if c.startswith("score.")]


def test_rows_hold_the_parameters_and_the_score_of_a_direct_run(tmp_path: Path) -> None:
    spec = load_spec(write_spec(tmp_path, {"parameters": {"strategy": ["frequency_split"], "program": [CORNER],
                                                          "cutoff_frequency_hz": [3.0, 5.0]}}))
    out = run_sweep(spec, tmp_path / "out", workers=1)
    frame = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert list(frame["cutoff_frequency_hz"]) == [3.0, 5.0]
    assert list(frame["status"]) == ["ok", "ok"]
    case = expand_cases(spec)[1]
    direct = score_recording(engine.run(parse_program(case.program_text, case.program_name), case.settings,
                                        case.config).recording)
    row = frame.iloc[1]
    assert row["case_id"] == case.case_id
    assert row["score.contour.max_m"] == direct.contour.max_m
    assert row["score.scanner.max_abs_m.x"] == direct.scanner.max_abs_m[0]
    assert row["score.segments.1.rms_m"] == direct.segments[1].rms_m
    assert row["wall_time_s"] > row["engine_wall_time_s"] > 0.0
    csv = pd.read_csv(tmp_path / "out" / "results.csv")
    numeric = [c for c in score_columns(frame) if pd.api.types.is_float_dtype(frame[c])]
    pd.testing.assert_frame_equal(csv[numeric], frame[numeric], check_exact=True)
    assert out.plot_path is not None and out.plot_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_failing_case_is_recorded_and_the_others_run(tmp_path: Path) -> None:
    spec = load_spec(write_spec(tmp_path, {"parameters": {"program": [CORNER], "at_mm": [[5000, 0], [0, 0]]}}))
    out = run_sweep(spec, tmp_path / "out", workers=1, plot=False)
    assert (out.n_run, out.n_failed) == (2, 1)
    frame = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert list(frame["status"]) == ["error", "ok"]
    assert "ProgramError" in frame["error"][0] and "outside the travel" in frame["error"][0]
    assert pd.isna(frame["score.contour.max_m"][0]) and frame["score.contour.max_m"][1] > 0.0


def test_a_rerun_skips_finished_cases_and_runs_only_new_ones(tmp_path: Path) -> None:
    first = {"parameters": {"program": [CORNER], "at_mm": [[5000, 0], [0, 0]]}}
    run_sweep(load_spec(write_spec(tmp_path, first)), tmp_path / "out", workers=1, plot=False)
    grown = {"parameters": {"program": [CORNER], "at_mm": [[5000, 0], [0, 0], [100, 0]]}}
    seen: list[dict[str, Any]] = []
    out = run_sweep(load_spec(write_spec(tmp_path, grown)), tmp_path / "out", workers=1, plot=False,
                    on_row=seen.append)
    assert (out.n_skipped, out.n_run) == (2, 1)
    assert [(r["at_x_mm"], r["status"]) for r in seen] == [(100.0, "ok")]
    assert list(out.results["at_x_mm"]) == [5000.0, 0.0, 100.0]
    retried = run_sweep(load_spec(write_spec(tmp_path, grown)), tmp_path / "out", workers=1, plot=False,
                        retry_failed=True)
    assert (retried.n_skipped, retried.n_run, retried.n_failed) == (2, 1, 1)
    assert len(pd.read_parquet(tmp_path / "out" / "results.parquet")) == 3


@pytest.mark.parametrize("workers", [1, 2])
def test_an_interrupt_leaves_consistent_results_and_the_rerun_completes(tmp_path: Path, workers: int) -> None:
    spec = load_spec(write_spec(tmp_path, THREE_CASES))

    def interrupt(row: dict[str, Any]) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path / "out", workers=workers, on_row=interrupt)
    frame = pd.read_parquet(tmp_path / "out" / "results.parquet")
    staged = [json.loads(line) for line in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    assert len(frame) == len(staged) == 1
    assert len(pd.read_csv(tmp_path / "out" / "results.csv")) == 1
    out = run_sweep(spec, tmp_path / "out", workers=1, plot=False)
    assert (out.n_skipped, out.n_run) == (1, 2)
    assert list(out.results["case_id"]) == [c.case_id for c in expand_cases(spec)]


def test_a_torn_last_staging_line_is_dropped(tmp_path: Path) -> None:
    staging = tmp_path / "results.jsonl"
    staging.write_text(json.dumps({"case_id": "a", "status": "ok"}) + "\n" + '{"case_id": "b", "sta')
    store = ResultStore(tmp_path)
    assert store.finished() == {"a"}
    store.add({"case_id": "c", "status": "error"})
    store.close()
    assert [json.loads(line)["case_id"] for line in staging.read_text().splitlines()] == ["a", "c"]
    assert ResultStore(tmp_path).finished(include_failed=False) == {"a"}


def test_cli_sweep_writes_the_tables_and_refuses_a_bad_spec(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = write_spec(tmp_path, {"parameters": {"program": [CORNER]}})
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    assert "1 cases run" in capsys.readouterr().out
    assert (tmp_path / "out" / "results.parquet").is_file() and (tmp_path / "out" / "summary.png").is_file()
    bad = write_spec(tmp_path, {"parameters": {"strategy": ["fast"]}}, "bad.yaml")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "bad")]) == 2
    assert "'parameters.strategy[0]' = 'fast' is not a strategy" in capsys.readouterr().err


def test_bags_are_written_for_the_selected_cases_and_score_like_the_row(tmp_path: Path) -> None:
    from hybridpos.bagio import load_recording

    data = {**THREE_CASES, "bags": {"cutoff_frequency_hz": [5.0]}}
    spec = load_spec(write_spec(tmp_path, data))
    out = run_sweep(spec, tmp_path / "out", workers=1, plot=False)
    with_bag = out.results[out.results["bag"] != ""]
    assert list(with_bag["cutoff_frequency_hz"]) == [5.0]
    row = with_bag.iloc[0]
    bag = tmp_path / "out" / row["bag"]
    assert bag.name == f"{row['case_id']}.mcap"
    assert score_recording(load_recording(bag)).contour.max_m == row["score.contour.max_m"]
    again = run_sweep(spec, tmp_path / "out", workers=1, plot=False, bags=True)  # the other two now want bags
    assert (again.n_skipped, again.n_run) == (1, 2)
    assert all((tmp_path / "out" / b).is_file() for b in again.results["bag"])


def test_kalman_models_are_prepared_once_per_plant_and_strategy(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    from hybridpos import model_cache
    from hybridpos.sweep import prepare_models

    calls: list[tuple[str, str]] = []
    monkeypatch.setattr(model_cache, "ensure_models",
                        lambda config, strategy, progress: calls.append((config.config_hash(), strategy)))
    spec = load_spec(write_spec(tmp_path, {"parameters": {
        "strategy": ["none", "kalman_acc", "kalman_current"], "program": [CORNER], "feed_m_min": [15, 21],
        "config.plant.bridge.horizontal.frequency_hz": [15.0, 20.0]}}))
    prepare_models(expand_cases(spec))
    assert len(calls) == len(set(calls)) == 2 * 2  # (2 plants) x (kalman_acc, kalman_current); feed is no plant
    assert {s for _, s in calls} == {"kalman_acc", "kalman_current"}
