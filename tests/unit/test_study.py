"""`hybridpos study paper`: parallel runs equal direct ones; a reduced study writes its figures and report;
(slow) the full study's figures within the required bounds."""

from pathlib import Path

import numpy as np
import pytest

from hybridpos.bench.accuracy_paper import paper_case_of
from hybridpos.bench.accuracy_paper import paper_cases as paper_cases_bench
from hybridpos.config import load_config
from hybridpos.study.cases import TABLE_1, Case, paper_cases
from hybridpos.study.paper import study_paper
from hybridpos.study.paper_report import side_by_side
from hybridpos.study.runner import run_all, run_case

SPLIT_R18 = [Case("13", "corner", "frequency_split", radius_mm=18.0, cutoff_frequency_hz=f) for f in (1.0, 3.0, 10.0)]


def test_parallel_runs_equal_the_same_runs_in_this_process() -> None:
    config = load_config()
    cases = [Case("x", "corner", "frequency_split", feed_m_min=50.0, radius_mm=r) for r in (5.0, 20.0)]
    results, friction = run_all(cases, config, friction_speeds_m_min=(), jobs=2)
    assert friction == []
    for case in cases:
        direct = run_case(case, config)
        assert results[case.key].max_m == direct.max_m
        np.testing.assert_array_equal(results[case.key].tcp_actual_m, direct.tcp_actual_m)


def test_paper_cases_cover_every_figure_once() -> None:
    cases = paper_cases()
    assert len({c.key for c in cases}) == len(cases) == 18
    assert {c.figure for c in cases} == {"12", "13", "14", "15", "16", "17"}


def test_reduced_study_writes_table_1_a_figure_and_the_report(tmp_path: Path) -> None:
    study = study_paper(tmp_path, load_config(), cases=SPLIT_R18, friction_speeds_m_min=(0.0, 13.0),
                        show_progress=False, log=lambda _: None)
    assert [p.speed_m_min for p in study.friction] == [0.0, 13.0]
    assert [p.force_n for p in study.friction] == pytest.approx([650.0, 567.6], rel=5e-3)
    names = sorted(p.name for p in study.files)
    assert names == ["fig13_split_cutoffs.png", "report.md", "table1_friction.png"]
    one_hz, three_hz = study.results[SPLIT_R18[0].key], study.results[SPLIT_R18[1].key]
    assert one_hz.saturation_s > 0.0 and three_hz.saturation_s == 0.0  # the 1 Hz lag exceeds the ±20 mm field
    report = (tmp_path / "report.md").read_text()
    assert "| Table 1 friction at 13 m/min | 567.6 N | " in report
    assert "frequency separation 1 Hz" in report and "![Fig. 13" in report
    assert (tmp_path / "programs" / f"{SPLIT_R18[0].key}.ngc").read_text().startswith("( hybridpos right-angle")


@pytest.mark.slow
def test_full_study_meets_the_required_bounds_and_writes_every_figure(tmp_path: Path) -> None:
    """Our column of report.md against the bounds of `bench accuracy` (hybridpos.bench.accuracy_paper), case by
    case, and Table 1 against the paper within 1 % (models from the cache, identified first when missing)."""
    study = study_paper(tmp_path, load_config(), show_progress=False)
    pngs = sorted(p.name for p in study.files if p.suffix == ".png")
    assert len(pngs) == 7
    bounded = {}
    for result in study.results.values():
        case = paper_case_of(result.case)
        if case is not None and case.required_m is not None:
            bounded[result.case.key] = (result.max_m, case.required_m)
    assert len(bounded) == 8  # Figs. 14, 15 (50 m/min), 16 and 17
    missed = {key: f"{ours * 1e6:.1f} µm > {limit * 1e6:g} µm" for key, (ours, limit) in bounded.items()
              if not ours <= limit}
    assert not missed, missed
    uncompensated = study.results[Case("16", "mousehole", "kalman_acc").key].max_true_m  # the calibration row
    calibration = paper_cases_bench()[0]
    assert calibration.strategy.strategy == "none" and calibration.lower_m <= uncompensated <= calibration.required_m
    assert {p.speed_m_min: p.force_n for p in study.friction} == pytest.approx(dict(TABLE_1), rel=0.01)
    report = (tmp_path / "report.md").read_text()
    for quantity, _, ours in side_by_side(study):
        assert f"| {quantity} |" in report and f"| {ours} |" in report
