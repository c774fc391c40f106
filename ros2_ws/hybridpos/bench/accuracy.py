"""`hybridpos bench accuracy`: every accuracy table in one run.

Batch engine, sensor noise on, fixed seeds, max contour error per DESIGN §9:
- `ideal`: the paper's cases at the bridge centre with the ideal scanner (hybridpos.bench.accuracy_paper);
- `off_centre`: mousehole and r18 at 50 m/min at y = −0.8 / +0.8 m, fixed vs scheduled Kalman
  (hybridpos.bench.accuracy_scheduled);
- `dynamic_scanner`: the ideal rows again with a realistic galvo, without and with pre-compensation
  (hybridpos.bench.accuracy_dynamic).
"""

from __future__ import annotations

import time
from typing import Any


def bench_accuracy() -> dict[str, Any]:
    from hybridpos.bench.accuracy_dynamic import accuracy_rows_dynamic
    from hybridpos.bench.accuracy_paper import accuracy_rows
    from hybridpos.bench.accuracy_scheduled import accuracy_rows_scheduled

    out: dict[str, Any] = {}
    for name, rows in (("ideal", accuracy_rows), ("off_centre", accuracy_rows_scheduled),
                       ("dynamic_scanner", accuracy_rows_dynamic)):
        started = time.perf_counter()
        out[name] = rows()
        out[f"{name}_wall_s"] = round(time.perf_counter() - started, 1)
    return out


def _table(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> str:
    def cell(value: Any) -> str:
        if value is None:
            return "—"
        return f"{value:.1f}" if isinstance(value, float) else str(value)

    body = [[cell(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(x) for x in col) for col in zip(columns, *body)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(line, widths)) for line in body]
    return "\n".join(lines)


def render(result: dict[str, Any]) -> str:
    """The three tables as text (µm)."""
    from hybridpos.bench.accuracy_paper import render_accuracy

    return "\n\n".join([
        f"ideal scanner, bridge centre ({result['ideal_wall_s']} s)\n" + render_accuracy(result["ideal"]),
        f"off centre, fixed vs scheduled Kalman ({result['off_centre_wall_s']} s)\n" + _table(
            result["off_centre"], ("case", "y_m", "strategy", "max_contour_um", "uncompensated_um", "required_um",
                                   "stretch_um")),
        f"dynamic scanner ({result['dynamic_scanner_wall_s']} s)\n" + _table(
            result["dynamic_scanner"], ("case", "max_um", "max_precompensated_um", "uncompensated_um",
                                        "saturation_s", "scanner")),
    ])
