"""Bound rows (hybridpos.bench.bounds): judged where they are built, found anywhere in a result, and
`hybridpos bench` exits 1 naming every row that misses its required bound."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from hybridpos.bench.bounds import bound_failures, bound_rows, judge
from hybridpos.cli import main
from hybridpos.commands import bench


def test_judge_checks_the_band_and_a_missing_figure_fails_only_when_bounded() -> None:
    assert judge("a", 20.0, upper=20.0)["met_required"] is True
    assert judge("a", 20.01, upper=20.0)["met_required"] is False
    assert judge("a", 1999.0, lower=2000.0, upper=3000.0)["met_required"] is False
    band = judge("a", 2469.0, lower=2000.0, upper=3000.0)
    assert band == {"label": "a", "measured": "2469.0 µm", "required": ">= 2000 µm and <= 3000 µm",
                    "met_required": True}
    assert judge("a", None, upper=1.0)["met_required"] is False and judge("a", None)["met_required"] is None
    assert judge("a", 5.0)["required"] == "reported" and judge("a", 5.0)["met_required"] is None


def _result(fault_ok: bool) -> dict[str, Any]:
    """A result as a new table would return it: rows in lists under dicts, and a row judged on two criteria."""
    fault = {"label": "accelerometer x stuck", "measured": "31 ms, 120 µm",
             "required": "detected <= 20 ms and <= 250 µm", "met_required": fault_ok}
    return {"ideal": [judge("mousehole, kalman_acc", 9.2, upper=20.0), judge("split order 2", 28e3)],
            "faults": {"rows": [fault], "wall_s": 3.0}, "speed": {"cycles_per_s": 357.0}}


def test_bound_rows_are_found_at_any_depth_and_only_false_ones_fail() -> None:
    assert [where for where, _ in bound_rows(_result(True))] == ["ideal[0]", "ideal[1]", "faults.rows[0]"]
    assert bound_failures(_result(True)) == []
    assert bound_failures(_result(False)) == [
        "faults.rows[0]: accelerometer x stuck: 31 ms, 120 µm, required detected <= 20 ms and <= 250 µm"]


def passing() -> dict[str, Any]:
    return _result(True)


def failing() -> dict[str, Any]:
    return _result(False)


@pytest.mark.parametrize(("function", "code"), [("passing", 0), ("failing", 1)])
def test_bench_exits_1_and_names_the_rows_that_miss_their_bound(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str], function: str,
                                                                code: int) -> None:
    monkeypatch.setitem(bench.BENCHMARKS, "fake", (__name__, function))
    for json_only in ((), ("--json",)):
        assert main(["bench", "fake", "--out-dir", str(tmp_path), *json_only]) == code
        err = capsys.readouterr().err
        assert ("FAIL faults.rows[0]: accelerometer x stuck" in err) == (code == 1)
    assert (tmp_path / "fake.json").is_file()
