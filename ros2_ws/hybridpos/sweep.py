"""Parameter sweeps (`hybridpos sweep`): the cases of a spec run on the batch engine, one result row each.

A case is run by `run_case`: parse the program (within the case's travel), `engine.run`, `score_recording`;
its row holds the case's parameters, `status` ("ok" | "error"), `error` (the exception, for a failing case),
`wall_time_s` (the case in its worker: parse + run + score) and every figure of `Score.to_dict()` flattened
as `score.<key>` (`score.contour.max_m`, `score.scanner.max_abs_m.x`, `score.segments.0.rms_m`, ...).

Cases run on a local process pool (spawned workers that ignore SIGINT; `workers=1` runs them in this process)
or on a dask.distributed cluster. Finished cases (found in the output directory by case id) are skipped, so a
re-run resumes. On Ctrl-C the pending cases are cancelled, the running ones end (at most one case each), the
tables are written and KeyboardInterrupt goes on.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from hybridpos.errors import BadInputError, HybridposError
from hybridpos.sweep_spec import Case, SweepSpec, expand_cases
from hybridpos.sweep_store import ResultStore

TABLE_EVERY_S = 5.0  # rewrite Parquet/CSV at most this often while running (and always at the end)
AXIS_SUFFIXES = ("x", "y", "z")
KALMAN_STRATEGIES = ("kalman_acc", "kalman_current")


@dataclass(frozen=True)
class SweepOutcome:
    out_dir: Path
    n_cases: int
    n_skipped: int  # finished before this run
    n_run: int
    n_failed: int  # of the cases run now
    results: pd.DataFrame  # every case of the spec that has a row, in case order
    plot_path: Path | None
    wall_time_s: float


def flatten(value: Any, prefix: str) -> dict[str, Any]:
    """Nested dicts/lists to one level: dict keys joined by '.', 3-lists get .x/.y/.z, other lists .0, .1, ..."""
    if isinstance(value, dict):
        return {k: v for key, item in value.items() for k, v in flatten(item, f"{prefix}.{key}").items()}
    if isinstance(value, list):
        names = AXIS_SUFFIXES if len(value) == 3 and not any(isinstance(v, dict) for v in value) else None
        return {k: v for i, item in enumerate(value)
                for k, v in flatten(item, f"{prefix}.{names[i] if names else i}").items()}
    return {prefix: value}


def _base_row(case: Case) -> dict[str, Any]:
    return {"case_id": case.case_id, **case.parameters, "config_hash": case.config.config_hash()}


def error_row(case: Case, error: str, wall_time_s: float = float("nan")) -> dict[str, Any]:
    return {**_base_row(case), "status": "error", "error": error, "wall_time_s": wall_time_s}


def run_case(case: Case) -> dict[str, Any]:
    """Run one case on the batch engine and score it; a failure becomes an error row (never an exception)."""
    from hybridpos import engine
    from hybridpos.scoring import score_recording
    from trajectory_node.gcode import parse_program

    started = time.perf_counter()
    try:
        program = parse_program(case.program_text, case.program_name, travel=case.config.travel)
        result = engine.run(program, case.settings, case.config)
        score = score_recording(result.recording)
    except Exception as exc:
        where = "" if isinstance(exc, HybridposError) else f" (at {traceback.extract_tb(exc.__traceback__)[-1]})"
        return error_row(case, f"{type(exc).__name__}: {exc}{where}", time.perf_counter() - started)
    return {**_base_row(case), "status": "ok", "error": "", "wall_time_s": time.perf_counter() - started,
            "engine_wall_time_s": result.wall_time_s, "cycles": result.cycles,
            "simulated_time_s": result.simulated_time_s, **flatten(score.to_dict(), "score")}


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _row_of(future: Future[dict[str, Any]], case: Case) -> dict[str, Any]:
    exc = future.exception()
    return future.result() if exc is None else error_row(case, f"worker failed: {type(exc).__name__}: {exc}")


def run_local(cases: Sequence[Case], workers: int) -> Iterator[dict[str, Any]]:
    """Rows as the cases finish, on `workers` spawned processes (in this process for 1)."""
    if workers <= 1 or len(cases) <= 1:
        yield from map(run_case, cases)
        return
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(min(workers, len(cases)), mp_context=context, initializer=_ignore_sigint) as pool:
        futures = {pool.submit(run_case, case): case for case in cases}
        try:
            for future in as_completed(futures):
                yield _row_of(future, futures[future])
        finally:
            cancelled = sum(f.cancel() for f in futures)
            running = sum(not f.done() for f in futures)
            if cancelled or running:
                print(f"sweep: cancelled {cancelled} pending cases; waiting for {running} running", file=sys.stderr)


def run_dask(cases: Sequence[Case], scheduler: str) -> Iterator[dict[str, Any]]:
    """Rows as the cases finish on the dask.distributed cluster at `scheduler` (e.g. tcp://host:8786)."""
    from distributed import Client, as_completed as dask_completed

    try:
        client = Client(scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise BadInputError(f"--dask-scheduler {scheduler}: cannot connect ({exc})") from None
    with client:
        futures = client.map(run_case, list(cases), key=[f"hybridpos-sweep-{c.case_id}" for c in cases])
        case_of = {f.key: c for f, c in zip(futures, cases)}
        try:
            for future in dask_completed(futures):
                case = case_of[future.key]
                if future.status == "error":
                    exc = future.exception()
                    yield error_row(case, f"worker failed: {type(exc).__name__}: {exc}")
                else:
                    yield future.result()
        finally:
            client.cancel([f for f in futures if not f.done()])


def prepare_models(cases: Sequence[Case], progress: Callable[[str], None] = print) -> None:
    """Identify, once in this process, the Kalman models the cases need and the cache lacks."""
    from compensator_node.model_cache import ensure_models

    seen: set[tuple[str, str]] = set()
    for case in cases:
        key = (case.config.config_hash(), case.settings.strategy)
        if case.settings.strategy in KALMAN_STRATEGIES and key not in seen:
            seen.add(key)
            ensure_models(case.config, case.settings.strategy, progress=progress)


def run_sweep(spec: SweepSpec, out_dir: Path, *, workers: int | None = None, scheduler: str | None = None,
              retry_failed: bool = False, plot: bool = True, on_start: Callable[[int, int], None] | None = None,
              on_row: Callable[[dict[str, Any]], None] | None = None) -> SweepOutcome:
    """Run the spec's unfinished cases into `out_dir` (results.parquet, results.csv, summary.png).

    `on_start(n_todo, n_skipped)` is called before the first case, `on_row(row)` after every finished one.
    """
    started = time.perf_counter()
    cases = expand_cases(spec)
    order = [c.case_id for c in cases]
    store = ResultStore(out_dir)
    done = store.finished(include_failed=not retry_failed)
    todo = [c for c in cases if c.case_id not in done]
    prepare_models(todo)
    if on_start is not None:
        on_start(len(todo), len(cases) - len(todo))
    rows = run_dask(todo, scheduler) if scheduler else run_local(todo, workers or os.cpu_count() or 1)
    n_run = n_failed = 0
    last_write = time.monotonic()
    try:
        for row in rows:
            store.add(row)
            n_run += 1
            n_failed += row["status"] != "ok"
            if on_row is not None:
                on_row(row)
            if time.monotonic() - last_write > TABLE_EVERY_S:
                store.write_tables(order)
                last_write = time.monotonic()
    finally:
        rows.close()
        frame = store.write_tables(order)
        store.close()
    plot_path = None
    if plot and not frame.empty:
        from hybridpos.sweep_plot import write_summary_plot

        plot_path = write_summary_plot(frame, out_dir / "summary.png", title=spec.path.name)
    return SweepOutcome(out_dir, len(cases), len(cases) - len(todo), n_run, n_failed, frame, plot_path,
                        time.perf_counter() - started)
