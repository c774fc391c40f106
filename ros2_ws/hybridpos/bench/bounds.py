"""Required bounds of benchmark rows, and how `hybridpos bench` finds the rows that miss them.

A *bound row* is any dict, at any depth of a benchmark's result (nested dicts and lists), with the key
`met_required`:
  True   the row's figure is within its required bound;
  False  it is not, or the case could not be run as specified: `hybridpos bench` prints the row and exits 1;
  None   the row is reported only (it has no required bound).
Beside it the row carries `label` (which case: "mousehole 21 m/min, kalman_acc"), `measured` (the figure as
text, "9.2 µm") and `required` (the bound as text, "<= 20 µm"), which is what the failure line prints.

The row judges itself, so any kind of bound fits: an upper limit or a band (`judge`), a ratio to another row
(the scheduled estimator at least 2x better than the fixed one), several criteria at once (a fault detected
within 20 ms *and* a max contour error <= 250 µm). A new table (robustness against model error, sensor faults)
plugs in by putting such rows into the dict its bench function returns: `bound_failures` finds
them wherever they are, and nothing in hybridpos.commands.bench changes. Its slow test is the generic one in
tests/unit/test_bench_accuracy.py, which runs `bench_accuracy()` and fails on every `bound_failures` line.
"""

from __future__ import annotations

from typing import Any


def judge(label: str, measured: float | None, *, upper: float | None = None, lower: float | None = None,
          unit: str = "µm", digits: int = 1) -> dict[str, Any]:
    """The bound keys of a row whose figure `measured` (in `unit`) must lie in [lower, upper].

    No bound at all: reported only (met_required None). No figure (`measured` None, the case was not run):
    fails when there is a bound."""
    parts = ([f">= {lower:g} {unit}"] if lower is not None else []) + ([f"<= {upper:g} {unit}"]
                                                                        if upper is not None else [])
    met: bool | None = None
    if parts:
        met = measured is not None and (upper is None or measured <= upper) and (lower is None or measured >= lower)
    return {"label": label, "measured": "not run" if measured is None else f"{measured:.{digits}f} {unit}",
            "required": " and ".join(parts) or "reported", "met_required": met}


def bound_rows(result: Any, where: str = "") -> list[tuple[str, dict[str, Any]]]:
    """(position in the result, row) of every bound row in `result`, in order."""
    if isinstance(result, dict):
        rows = [(where, result)] if "met_required" in result else []
        return rows + [row for key, value in result.items() for row in bound_rows(value, f"{where}.{key}".lstrip("."))]
    if isinstance(result, list | tuple):
        return [row for i, value in enumerate(result) for row in bound_rows(value, f"{where}[{i}]")]
    return []


def bound_failures(result: Any) -> list[str]:
    """One line per bound row that misses its required bound: where, which case, measured, required."""
    return [f"{where}: {row.get('label', '?')}: {row.get('measured', '?')}, required {row.get('required', '?')}"
            for where, row in bound_rows(result) if row["met_required"] is False]
