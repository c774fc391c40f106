"""`hybridpos sweep SPEC.yaml`: a parameter study on the batch engine, on a local process pool or a dask cluster."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from hybridpos.errors import BadInputError

UM_PER_M = 1e6


def _workers(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="parameter study over strategies, programs, feeds, cut-offs, noise, ...",
                       description="Run every case of a sweep spec (grid or random search, see "
                                   "ros2_ws/config/sweeps/example.yaml) on the batch engine and write one row per "
                                   "case to results.parquet and results.csv, plus summary.png. Finished cases "
                                   "are skipped, so a re-run resumes; Ctrl-C keeps the results so far.")
    p.add_argument("spec", type=Path, help="sweep spec (YAML)")
    p.add_argument("--out", type=Path, metavar="DIR", help="output directory (default: reports/sweep/<spec name>)")
    p.add_argument("--workers", type=_workers, metavar="N",
                   help=f"local worker processes (default: all {os.cpu_count()} cores; "
                   "1 runs in this process)")
    p.add_argument("--dask-scheduler", metavar="ADDRESS", help="run on a dask.distributed cluster instead "
                   "(e.g. tcp://host:8786); its workers need hybridpos installed, and for bags and Kalman "
                   "models the same file system")
    p.add_argument("--retry-failed", action="store_true", help="run again the cases that failed before")
    p.add_argument("--bags", action="store_true", help="write an MCAP bag of every case to <out>/bags/ (default: "
                   "the spec's `bags`); finished cases without one are run again")
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hybridpos.sweep import run_sweep
    from hybridpos.sweep_spec import load_spec

    if args.workers is not None and args.dask_scheduler:
        raise BadInputError("--workers is for the local pool; the dask cluster has its own workers")
    spec = load_spec(args.spec)
    out = args.out or Path("reports") / "sweep" / args.spec.stem
    bar: list[Any] = []

    def start(n_todo: int, n_skipped: int) -> None:
        where = f"dask cluster {args.dask_scheduler}" if args.dask_scheduler else \
            f"{min(args.workers or os.cpu_count() or 1, max(n_todo, 1))} local worker(s)"
        print(f"sweep {args.spec}: {n_todo + n_skipped} cases, {n_skipped} finished before, {n_todo} to run "
              f"on {where}; results in {out}/")
        bar.append(tqdm(total=n_todo, unit="case", file=sys.stderr, disable=None))  # no bar off a terminal

    def row(r: dict[str, Any]) -> None:
        if r["status"] != "ok":
            tqdm.write(f"case {r['case_id']} ({r['strategy']}, {r['program']}) failed: {r['error']}", file=sys.stderr)
        bar[0].update()

    try:
        outcome = run_sweep(spec, out, workers=args.workers, scheduler=args.dask_scheduler,
                            retry_failed=args.retry_failed, bags=True if args.bags else None, on_start=start,
                            on_row=row)
    except KeyboardInterrupt:
        print(f"sweep interrupted: the finished cases are in {out}/results.parquet; run the same command to "
              "resume", file=sys.stderr)
        return 1
    finally:
        if bar:
            bar[0].close()
    frame = outcome.results
    ok = frame[frame["status"] == "ok"] if not frame.empty else frame
    print(f"{outcome.n_run} cases run in {outcome.wall_time_s:.1f} s ({outcome.n_failed} failed), "
          f"{outcome.n_skipped} skipped; {len(ok)} of {outcome.n_cases} ok in total")
    if not ok.empty:
        best = ok.loc[ok["score.contour.max_m"].idxmin()]
        print(f"smallest max contour error: {best['score.contour.max_m'] * UM_PER_M:.1f} µm "
              f"(case {best['case_id']}: {best['strategy']}, {best['program']})")
    print(f"results: {out / 'results.parquet'}, {out / 'results.csv'}"
          + (f"; plot: {outcome.plot_path}" if outcome.plot_path else ""))
    return 1 if outcome.n_failed else 0
