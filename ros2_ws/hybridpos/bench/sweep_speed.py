"""Sweep benchmark (for `hybridpos bench sweep`): cases per minute for the mousehole, one process vs the pool.

The same `n_cases` mousehole cases (frequency_split at different cut-offs, no bags) run twice from scratch:
with `workers=1` (in this process) and on the local pool with every core. Wall times are of the whole
`run_sweep` (expansion, pool start-up with its spawned imports, cases, tables; no plot), so the pool figure
includes its start-up cost; `case_wall_time_s` and `case_cpu_time_s` are the mean wall and CPU time of one
case inside its worker (wall >> CPU means the cores were shared: the 1-minute load average before and after
is reported with the figures).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from hybridpos.sweep import run_sweep
from hybridpos.sweep_spec import load_spec

S_PER_MIN = 60.0


def _spec_text(n_cases: int) -> str:
    cutoffs = ", ".join(f"{f:g}" for f in np.round(np.linspace(1.0, 6.0, n_cases), 6))
    return ("parameters:\n  strategy: [frequency_split]\n  program: [mousehole]\n"
            f"  cutoff_frequency_hz: [{cutoffs}]\n")


def bench_sweep(n_cases: int = 16) -> dict[str, Any]:
    workers = os.cpu_count() or 1
    out: dict[str, Any] = {"program": "mousehole", "strategy": "frequency_split", "n_cases": n_cases,
                           "pool_workers": workers, "load_average_1min_before": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory() as tmp:
        spec_path = Path(tmp) / "bench.yaml"
        spec_path.write_text(_spec_text(n_cases))
        spec = load_spec(spec_path)
        for name, n_workers in (("one_process", 1), ("pool", workers)):
            result = run_sweep(spec, Path(tmp) / name, workers=n_workers, plot=False)
            if result.n_failed or result.n_run != n_cases:
                raise RuntimeError(f"bench sweep: {result.n_failed} of {result.n_run} cases failed")
            out[name] = {"wall_time_s": round(result.wall_time_s, 3),
                         "cases_per_min": round(n_cases / result.wall_time_s * S_PER_MIN, 2),
                         "case_wall_time_s": round(float(result.results["wall_time_s"].mean()), 3),
                         "case_cpu_time_s": round(float(result.results["cpu_time_s"].mean()), 3)}
    out["speedup"] = round(out["one_process"]["wall_time_s"] / out["pool"]["wall_time_s"], 3)
    out["load_average_1min_after"] = round(os.getloadavg()[0], 2)
    return out
