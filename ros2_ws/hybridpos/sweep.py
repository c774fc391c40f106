"""Parameter sweeps (`hybridpos sweep`): the cases of a spec run on the batch engine, one result row each.

A case is run by `run_case`: parse the program (within the case's travel), `engine.run`, `score_recording`;
its row holds the case's parameters, `config_hash`, `status` ("ok" | "error"), `error` (the exception, for a
failing case), `bag` (its path relative to the results, or ""), `wall_time_s` and `cpu_time_s` (the case in its
worker: parse + run + score + bag), the engine's `cycles`, `simulated_time_s` and `engine_wall_time_s`, and
every figure of `Score.to_dict()` flattened as `score.<key>` (`score.contour.max_m`,
`score.scanner.max_abs_m.x`, `score.segments.0.rms_m`, ...).

Cases run on a local process pool (spawned workers that ignore SIGINT; `workers=1` runs them in this process)
or on a dask.distributed cluster. Finished cases (found in the output directory by case id) are skipped, so a
re-run resumes. On Ctrl-C the pending cases are cancelled, the started ones (one per worker, plus one handed
out) end and are recorded, the tables are written and KeyboardInterrupt goes on.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hybridpos.errors import BadInputError, HybridposError
from hybridpos.recording import Recording
from hybridpos.sweep_spec import Case, SweepSpec, expand_cases

if TYPE_CHECKING:  # pandas only in the parent: a spawned worker starts ~0.5 s faster without it
    import pandas as pd

    from hybridpos.sweep_store import ResultStore

TABLE_EVERY_S = 5.0  # rewrite Parquet/CSV at most this often while running (and always at the end)
AXIS_SUFFIXES = ("x", "y", "z")
CONNECT_TIMEOUT_S = 10.0  # to the dask scheduler
TIMING_COLUMNS = ("wall_time_s", "cpu_time_s", "engine_wall_time_s")  # the only columns that vary between runs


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
    return {**_base_row(case), "status": "error", "error": error, "bag": "", "wall_time_s": wall_time_s}


def write_case_bag(case: Case, recording: Recording) -> Path:
    """The case's program and the MCAP bag of its run in `case.bag_dir` (the bag appears complete or not at all)."""
    from hybridpos.bagexport import write_bag

    directory = Path(case.bag_dir)
    directory.mkdir(parents=True, exist_ok=True)
    program = directory / case.program_name
    program.write_text(case.program_text)
    bag = directory / f"{case.case_id}.mcap"
    tmp = directory / f".{bag.name}.tmp"
    write_bag(recording, tmp, program_file=program, config=case.config)
    os.replace(tmp, bag)
    return bag


def run_case(case: Case) -> dict[str, Any]:
    """Run one case on the batch engine and score it; a failure becomes an error row (never an exception)."""
    from hybridpos import engine
    from hybridpos.scoring import score_recording
    from trajectory_node.gcode import parse_program

    started, cpu_started = time.perf_counter(), time.process_time()
    try:
        program = parse_program(case.program_text, case.program_name, travel=case.config.travel)
        result = engine.run(program, case.settings, case.config)
        score = score_recording(result.recording)
        bag = write_case_bag(case, result.recording) if case.bag_dir else None
    except Exception as exc:
        where = "" if isinstance(exc, HybridposError) else f" (at {traceback.extract_tb(exc.__traceback__)[-1]})"
        return error_row(case, f"{type(exc).__name__}: {exc}{where}", time.perf_counter() - started)
    return {**_base_row(case), "status": "ok", "error": "", "bag": "" if bag is None else str(bag),
            "wall_time_s": time.perf_counter() - started, "cpu_time_s": time.process_time() - cpu_started,
            "engine_wall_time_s": result.wall_time_s,
            "cycles": result.cycles, "simulated_time_s": result.simulated_time_s,
            **flatten(score.to_dict(), "score")}


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _row_of(future: Future[dict[str, Any]], case: Case) -> dict[str, Any]:
    exc = future.exception()
    return future.result() if exc is None else error_row(case, f"worker failed: {type(exc).__name__}: {exc}")


def run_local(cases: Sequence[Case], workers: int) -> Generator[dict[str, Any], None, None]:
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
        except KeyboardInterrupt:
            cancelled = sum(f.cancel() for f in futures)
            started = [f for f in futures if not f.done()]
            print(f"sweep: interrupted: {cancelled} pending cases cancelled; recording the {len(started)} started "
                  "ones as they end (Ctrl-C again to drop them)", file=sys.stderr)
            for future in as_completed(started):
                yield _row_of(future, futures[future])
            raise
        finally:
            for future in futures:
                future.cancel()


def run_dask(cases: Sequence[Case], scheduler: str) -> Generator[dict[str, Any], None, None]:
    """Rows as the cases finish on the dask.distributed cluster at `scheduler` (e.g. tcp://host:8786)."""
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise BadInputError("--dask-scheduler needs dask.distributed, which is not installed: "
                            "pip install 'hybridpos[cluster]' (make demo / make test install it)") from None

    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise BadInputError(f"--dask-scheduler {scheduler}: cannot connect ({exc})") from None
    with client:
        futures = client.map(run_case, list(cases), key=[f"hybridpos-sweep-{c.case_id}" for c in cases])
        case_of = {f.key: c for f, c in zip(futures, cases)}
        try:
            for future in dask_completed(futures):
                case = case_of[future.key]
                if future.status == "error":
                    failure = future.exception()
                    yield error_row(case, f"worker failed: {type(failure).__name__}: {failure}")
                else:
                    yield future.result()
        finally:
            client.cancel([f for f in futures if not f.done()])


def prepare_models(cases: Sequence[Case], progress: Callable[[str], None] = print) -> None:
    """Identify, once in this process, the Kalman models the cases need and the cache lacks."""
    from hybridpos.model_cache import SIGNAL_OF_STRATEGY, ensure_models

    seen: set[tuple[str, str]] = set()
    for case in cases:
        key = (case.config.config_hash(), case.settings.strategy)
        if case.settings.strategy in SIGNAL_OF_STRATEGY and key not in seen:
            seen.add(key)
            ensure_models(case.config, case.settings.strategy, progress=progress)


def _finished(store: ResultStore, case: Case, retry_failed: bool) -> bool:
    """A row that counts: ok (or failed, unless retried), with its bag if the case asks for one."""
    row = store.rows.get(case.case_id)
    if row is None or (retry_failed and row["status"] != "ok"):
        return False
    if case.bag_dir and row["status"] == "ok":
        return bool(row.get("bag")) and (store.out_dir / row["bag"]).is_file()
    return True


def run_sweep(spec: SweepSpec, out_dir: Path, *, workers: int | None = None, scheduler: str | None = None,
              retry_failed: bool = False, bags: bool | None = None, plot: bool = True,
              on_start: Callable[[int, int], None] | None = None,
              on_row: Callable[[dict[str, Any]], None] | None = None) -> SweepOutcome:
    """Run the spec's unfinished cases into `out_dir` (results.parquet, results.csv, summary.png, bags/).

    `bags` True/False overrides the spec's `bags` for every case. `on_start(n_todo, n_skipped)` is called before
    the first case, `on_row(row)` after every finished one.
    """
    from hybridpos.sweep_store import ResultStore

    started = time.perf_counter()
    bag_root = out_dir.resolve() / "bags"
    cases = [replace(c, bag_dir=str(bag_root / c.case_id)) if (spec.wants_bag(c) if bags is None else bags) else c
             for c in expand_cases(spec)]
    order = [c.case_id for c in cases]
    store = ResultStore(out_dir)
    todo = [c for c in cases if not _finished(store, c, retry_failed)]
    prepare_models(todo)
    if on_start is not None:
        on_start(len(todo), len(cases) - len(todo))
    rows = run_dask(todo, scheduler) if scheduler else run_local(todo, workers or os.cpu_count() or 1)
    n_run = n_failed = 0
    last_write = time.monotonic()
    try:
        for row in rows:
            if row["bag"]:  # the worker's absolute path, stored relative to the results
                row["bag"] = os.path.relpath(row["bag"], out_dir)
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
