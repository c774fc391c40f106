"""The score must not flatter: path lag catches a run whose TCP stays on the geometry but stops
following the path; a run that did not reach its end is incomplete (first line of the Markdown, exit 1); the
outcome and the detected faults come from the bag."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from compensator_node.strategy import SettingsError, StrategySettings
from hybridpos import cli, engine
from hybridpos.bagexport import write_bag
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.diagnostics import ERROR, WARN, StatusLog
from hybridpos.outcome import run_outcome
from hybridpos.recording import FineSeries, PvaSeries, Recording, VectorSeries
from hybridpos.report import render_markdown
from hybridpos.scoring import score_recording

MOUSEHOLE = PROGRAM_DIR / "mousehole.ngc"


@pytest.fixture(scope="module")
def config():  # type: ignore[no-untyped-def]
    return load_config()


def test_a_cut_off_that_once_scored_best_is_refused_and_a_lagging_one_is_caught_by_the_path_lag(config) -> None:  # type: ignore[no-untyped-def]
    """0.001 Hz scored 3.85 µm max (the best of all) while path speed fell 99.996 %: now refused (bounds at
    0.01 Hz). At an accepted 0.02 Hz the TCP trails the setpoint by tens of mm, which the headline shows."""
    with pytest.raises(SettingsError, match="cutoff_frequency_hz"):
        StrategySettings("frequency_split", cutoff_frequency_hz=0.001)
    nominal = score_recording(engine.run(MOUSEHOLE, StrategySettings("frequency_split"), config).recording)
    slow = score_recording(engine.run(MOUSEHOLE, StrategySettings("frequency_split", cutoff_frequency_hz=0.02),
                                      config).recording)
    assert nominal.path_lag.max_distance_m < 1e-3 and nominal.path_lag.max_time_s < 0.005  # measured 0.82 mm, 2.3 ms
    assert slow.path_lag.max_distance_m > 0.05 and slow.path_lag.max_time_s > 0.1  # measured 60.3 mm, 160 ms
    assert slow.speed.mean_deviation_pct < -50.0  # measured -63 %
    md = render_markdown(slow)
    assert "## Path lag of the TCP behind the setpoint" in md and f"| {slow.path_lag.max_distance_m * 1e3:.3f} |" in md


def _truncated(recording: Recording, cycles: int) -> Recording:
    """The recording of a run that died after `cycles` cycles (its recorder closed the bag cleanly)."""
    def vec(v: VectorSeries) -> VectorSeries:
        return VectorSeries(v.stamps_ns[:cycles], v.values[:cycles])

    def pva(p: PvaSeries) -> PvaSeries:
        return PvaSeries(*(np.asarray(x)[:cycles] for x in (p.stamps_ns, p.p0, p.v0, p.a0, p.p1, p.v1, p.a1)))

    def fine(f: FineSeries) -> FineSeries:
        keep = f.times_ns <= recording.setpoint.stamps_ns[cycles - 1]
        return FineSeries(f.times_ns[keep], f.points_m[keep])

    r = recording
    return Recording(r.config_yaml, r.program_name, r.program_text, r.metadata, r.control_period_ns, pva(r.setpoint),
                     pva(r.machine_command), pva(r.scanner_command), vec(r.scale_position), vec(r.scale_velocity),
                     vec(r.specific_force), vec(r.drive_current), fine(r.tcp_true), fine(r.tcp_actual),
                     vec(r.scanner_state), vec(r.tcp_error), r.diagnostics[:0])


def test_a_run_that_died_before_its_end_is_incomplete_says_so_first_and_score_exits_1(  # type: ignore[no-untyped-def]
        config, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The issue's run died at 3.3 s of 14.7 s and scored exit 0 with bag_cut false: the same, on the mousehole."""
    run = engine.run(MOUSEHOLE, StrategySettings("frequency_split"), config).recording
    died = _truncated(run, 600)  # mid-notch, of 866 cycles
    bag = tmp_path / "died.mcap"
    write_bag(died, bag, program_file=MOUSEHOLE, config=config)
    assert cli.main(["score", str(bag)]) == 1
    md = (tmp_path / "died.score.md").read_text()
    assert md.startswith("**INCOMPLETE RUN, outcome failed**: the recording ends at 0.5990 s of 0.8650 s")
    data = json.loads((tmp_path / "died.score.json").read_text())
    assert (data["run_complete"], data["outcome"], data["bag_cut"]) == (False, "failed", False)
    assert capsys.readouterr().out.startswith("INCOMPLETE RUN (the recording ends at 0.5990 s")
    whole = tmp_path / "whole.mcap"
    write_bag(run, whole, program_file=MOUSEHOLE, config=config)
    assert cli.main(["score", str(whole)]) == 0
    assert json.loads((tmp_path / "whole.score.json").read_text())["run_complete"] is True


def test_statuses_are_rate_limited_by_stamp_and_faults_go_out_at_once() -> None:
    log = StatusLog("compensator_node", 1_000_000)
    kept = [log.report(k * 1_000_000, WARN, "estimator", "bridging") for k in range(250)]
    assert [d.stamp_ns for d in kept if d] == [0, 100_000_000, 200_000_000]
    fault = log.fault(5_000_000, ERROR, "accelerometer", "x", "stuck", "left out", "flat line")
    assert (fault.name, fault.values) == ("compensator_node", {"signal": "accelerometer", "axis": "x",
                                                               "kind": "stuck", "test": "flat line"})
    assert log.report(6_000_000, ERROR, "error", "stop", force=True) is not None


def test_the_outcome_follows_design_section_10() -> None:
    log = StatusLog("compensator_node", 1_000_000)
    bridged = log.fault(1, WARN, "linear_scale", "x", "nan", "bridged", "non-finite")
    left_out = log.fault(2, ERROR, "linear_scale", "x", "nan", "left out", "non-finite")
    stop = StatusLog("scanner_node", 1_000_000).report(3, ERROR, "error", "scan_x stuck; controlled stop", force=True)
    assert run_outcome([bridged], True) == ("completed", "")
    assert run_outcome([bridged, left_out], True)[0] == "degraded"
    assert run_outcome([left_out, stop], False) == ("failed", "scanner_node: error at 3 ns: scan_x stuck; "
                                                              "controlled stop")
    assert run_outcome([], False) == ("failed", "the run did not reach its last stamp")
