"""`hybridpos bench accuracy` rows: the paper's cases, scored on the batch engine, feed-reduced cases refused;
(slow) every row of every table within its required bound."""

from types import SimpleNamespace
from typing import Any

import pytest

from compensator_node.strategy import StrategySettings
from hybridpos.bench.accuracy import bench_accuracy
from hybridpos.bench.accuracy_paper import (
    AccuracyCase,
    _program_text,
    _row,
    accuracy_rows,
    paper_cases,
    render_accuracy,
)
from hybridpos.bench.bounds import bound_failures, bound_rows
from hybridpos.programs import shipped_programs

UM = 1e-6


def test_paper_cases_are_the_issue_table_on_the_shipped_programs() -> None:
    cases = paper_cases()
    assert [(c.program, c.strategy.strategy) for c in cases] == [
        ("mousehole.ngc", "none"), ("mousehole.ngc", "frequency_split"), ("mousehole.ngc", "frequency_split"),
        ("mousehole.ngc", "kalman_acc"), ("mousehole.ngc", "kalman_current"),
        *[(f"corner_r{r}.ngc", "kalman_acc") for r in (2, 5, 10, 20)], ("corner_r18_f50.ngc", "kalman_acc")]
    assert [c.strategy.filter_order for c in cases[1:3]] == [1, 2]
    programs = shipped_programs()
    assert all(_program_text(c.program) == programs[c.program] for c in cases)


@pytest.fixture(scope="module")
def rows() -> list[dict]:
    none = StrategySettings("none")
    cases = (
        AccuracyCase("mousehole calibration", "mousehole.ngc", none, "2.5 mm", "calibration ±20 %", 3000 * UM, None,
                     lower_m=2000 * UM),
        AccuracyCase("corner r20, tight", "corner_r20.ngc", none, "-", "<= 1 µm", 1 * UM, 0.5 * UM),
        AccuracyCase("corner r20, loose", "corner_r20.ngc", none, "-", "<= 1 m", 1.0, 0.9),
        AccuracyCase("corner r2 at 50 m/min", "corner_r2_f50.ngc", none, "-", "<= 1 m", 1.0, 0.9),
    )
    return accuracy_rows(cases=cases)


def test_rows_give_ours_beside_the_uncompensated_figure_and_judge_the_limits(rows: list[dict]) -> None:
    calibration, tight, loose, _ = rows
    assert calibration["ours_um"] == pytest.approx(calibration["uncompensated_um"], rel=1e-12)  # none: same run
    assert 2000 <= calibration["ours_um"] <= 3000 and calibration["result"] == "pass"  # measured 2469 µm
    assert tight["result"] == "FAIL" and tight["met_required"] is False
    assert bound_failures(rows) == ["[1]: corner r20, tight, none: 690.9 µm, required <= 1 µm",
                                    "[3]: corner r2 at 50 m/min, none: not run (feed reduced), required <= 1 m"]
    assert loose["result"] == "pass (stretch)" and loose["met_stretch"] is True
    assert tight["uncompensated_um"] == pytest.approx(690.9, abs=1.0)  # r20 at 21 m/min, no compensation


def test_a_case_whose_feed_is_reduced_is_not_scored_and_fails(rows: list[dict]) -> None:
    reduced = rows[3]  # r = 2 mm at 50 m/min needs 347 m/s² > the 100 m/s² centripetal limit
    assert reduced["result"] == "FAIL" and reduced["ours_um"] is None and reduced["uncompensated_um"] is None
    assert "feed reduced" in reduced["note"] and "50 m/min reduced" in reduced["note"]


def test_render_prints_every_row_with_both_figures_and_the_notes(rows: list[dict]) -> None:
    text = render_accuracy(rows)
    lines = text.splitlines()
    assert lines[0].split()[:2] == ["case", "strategy"] and "uncomp. µm" in lines[0]
    assert f"{rows[0]['ours_um']:.1f}" in lines[2] and "pass" in lines[2]
    assert "row 4 (corner r2 at 50 m/min, none): not the paper's case, feed reduced" in text


def _score(contour_um: float, focus_um: float) -> Any:
    """What a row reads of a Score."""
    return SimpleNamespace(contour=SimpleNamespace(max_m=contour_um * UM), focus=SimpleNamespace(max_m=focus_um * UM),
                           scanner=SimpleNamespace(saturation_time_s=0.0))


def test_a_compensation_that_moves_the_focus_where_the_machine_does_not_fails_its_row() -> None:
    """kalman_current once scored 43.7 µm of contour (a pass) with the focus 44.75 µm off on the mousehole."""
    case = AccuracyCase("mousehole", "mousehole.ngc", StrategySettings("kalman_current"), "190 µm", "<= 190 µm",
                        190 * UM, 50 * UM)
    moved = _row(case, _score(43.7, 44.75), _score(2469.2, 0.0), [])
    assert moved["result"] == "FAIL" and moved["met_required"] is False and moved["focus_um"] == pytest.approx(44.75)
    assert "moves the focus 44.8 µm off, the machine alone 0.0 µm" in moved["note"]
    assert moved["measured"] == "43.7 µm, focus 44.8 µm (machine alone 0.0 µm)"
    kept = _row(case, _score(43.7, 0.14), _score(2469.2, 0.0), [])
    assert kept["result"] == "pass (stretch)" and kept["note"] == "" and kept["measured"] == "43.7 µm"


@pytest.fixture(scope="module")
def bench() -> dict[str, Any]:
    """The whole `hybridpos bench accuracy` result (slow: about 40 batch runs; models from the cache, identified
    first when missing)."""
    return bench_accuracy()


# bounded rows each table has at least (a row that lost its bound would otherwise pass silently)
BOUNDED_ROWS = {"ideal": 9, "off_centre": 4, "dynamic_scanner": 9}


@pytest.mark.slow
def test_every_row_of_bench_accuracy_meets_its_required_bound(bench: dict[str, Any]) -> None:
    """The generic check (hybridpos.bench.bounds): any table's rows, the robustness and fault rows included."""
    failures = bound_failures(bench)
    assert not failures, "rows that miss their required bound:\n" + "\n".join(failures)
    for table, at_least in BOUNDED_ROWS.items():
        bounded = [row for _, row in bound_rows(bench[table]) if row["met_required"] is not None]
        assert len(bounded) >= at_least, table


@pytest.mark.slow
def test_the_dynamic_scanner_lag_costs_accuracy_that_the_precompensation_gives_back(bench: dict[str, Any]) -> None:
    rows = {r["case"]: r for r in bench["dynamic_scanner"]}
    assert rows["mousehole 21 m/min, kalman_acc"]["max_um"] > 30.0  # 0.33 ms galvo lag on ≈ 0.3 m/s: tens of µm
    for radius in (2, 5, 10, 20):
        row = rows[f"corner r = {radius} mm at 21 m/min, kalman_acc"]
        assert row["max_um"] > 2 * row["max_precompensated_um"]
    assert rows["mousehole 21 m/min, none"]["max_precompensated_um"] is None
