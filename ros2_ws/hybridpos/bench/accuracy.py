"""`hybridpos bench accuracy`: every accuracy table in one run.

Batch engine, sensor noise on, fixed seeds, max contour error per DESIGN §9:
- `ideal`: the paper's cases at the bridge centre with the ideal scanner (hybridpos.bench.accuracy_paper);
- `off_centre`: mousehole and r18 at 50 m/min at y = −0.8 / +0.8 m, fixed vs scheduled Kalman
  (hybridpos.bench.accuracy_scheduled);
- `dynamic_scanner`: the ideal rows again with a realistic galvo, without and with pre-compensation
  (hybridpos.bench.accuracy_dynamic);
- `robustness`: the machine differs from its model (hybridpos.bench.accuracy_robust);
- `faults`: the fault targets, noise on and off, and `fault_matrix`: every fault kind × signal × Kalman
  strategy on x (hybridpos.bench.accuracy_faults).
Every row with a required bound is a bound row (hybridpos.bench.bounds): `hybridpos bench accuracy` exits 1 and
names the rows that miss theirs. A new table joins by adding its rows function to TABLES.
"""

from __future__ import annotations

import importlib
import time
from typing import Any

# table name -> (module, rows function); each function returns the table's rows (dicts)
TABLES = {"ideal": ("hybridpos.bench.accuracy_paper", "accuracy_rows"),
          "off_centre": ("hybridpos.bench.accuracy_scheduled", "accuracy_rows_scheduled"),
          "dynamic_scanner": ("hybridpos.bench.accuracy_dynamic", "accuracy_rows_dynamic"),
          "robustness": ("hybridpos.bench.accuracy_robust", "accuracy_rows_robust"),
          "faults": ("hybridpos.bench.accuracy_faults", "accuracy_rows_faults"),
          "fault_matrix": ("hybridpos.bench.accuracy_faults", "fault_matrix_rows")}


def bench_accuracy(tables: tuple[str, ...] = tuple(TABLES)) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in tables:
        module, function = TABLES[name]
        rows = getattr(importlib.import_module(module), function)
        started = time.perf_counter()
        out[name] = rows()
        out[f"{name}_wall_s"] = round(time.perf_counter() - started, 1)
    return out


def _table(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> str:
    def cell(value: Any) -> str:
        if value is None:
            return "—"
        if isinstance(value, bool):  # met_required
            return "pass" if value else "FAIL"
        return f"{value:.1f}" if isinstance(value, float) else str(value)

    body = [[cell(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(x) for x in col) for col in zip(columns, *body)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(line, widths)) for line in body]
    return "\n".join(lines)


# table name -> (title, columns); the ideal table renders as hybridpos.bench.accuracy_paper does
LAYOUT: dict[str, tuple[str, tuple[str, ...]]] = {
    "ideal": ("ideal scanner, bridge centre", ()),
    "off_centre": ("off centre, fixed vs scheduled Kalman",
                   ("case", "y_m", "strategy", "max_contour_um", "uncompensated_um", "stretch_um", "required",
                    "met_required")),
    "dynamic_scanner": ("dynamic scanner", ("case", "max_um", "max_precompensated_um", "uncompensated_um",
                                            "saturation_s", "required", "met_required", "scanner")),
    "robustness": ("robustness: models of the nominal machine, the machine varied",
                   ("case", "strategy", "ours_um", "fixed_um", "required", "stretch_um", "result", "note")),
    "faults": ("faults, mousehole 21 m/min, fault at 0.55 s",
               ("case", "strategy", "sensors", "required", "stretch_um", "ours_um", "nominal_um", "latency_ms",
                "outcome", "result")),
    "fault_matrix": ("fault matrix, mousehole 21 m/min, fault at 0.55 s",
                     ("case", "strategy", "exit_code", "outcome", "nothing_lost", "detected_as", "latency_ms",
                      "max_contour_um", "nominal_um", "met_required")),
}


def render(result: dict[str, Any]) -> str:
    """The tables in `result` as text (µm, ms)."""
    from hybridpos.bench.accuracy_paper import render_accuracy

    parts = []
    for name, (title, columns) in LAYOUT.items():
        if name in result:
            body = render_accuracy(result[name]) if name == "ideal" else _table(result[name], columns)
            parts.append(f"{title} ({result[f'{name}_wall_s']} s)\n{body}")
    return "\n\n".join(parts)
