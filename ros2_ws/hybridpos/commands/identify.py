"""`hybridpos identify --axis x|y|z|all --signal acc|current [--at-y-m Y | --schedule | --timing-out FILE]`.

Drives the plant directly with the identification excitation (compensator_node.identify) and writes one
model file pair per axis (compensator_node.statespace) into the model cache of the plant configuration, or
into --model-dir. `--schedule` identifies what the scheduled strategies need and the cache lacks: every axis at
every y of the schedule grid, and the sensor timing the models are made with. `--timing-out` identifies only
the sensor timing (delay, bandwidth) of this configuration into a file, for `timing_file` of the scheduled
strategies when the sensor changed after the models were made.

Every model identified gets its report in --report-dir (default reports/identify/, hybridpos.identify_report):
measured and modelled frequency response, measured and simulated runs, the fits, and a WARNING line for any
fit below 80 % with what to do. The models are identified in parallel (one per worker process, `--jobs`,
default one per core); a progress bar counts them, with the time left. The centre model of an axis (no
`--at-y-m`) and the schedule's y = 0 model come from the same runs, so `--axis all` stores both and
`--schedule` then leaves y = 0 out.
With `--scenario` carrying `plant_actual` (DESIGN §10) the identification measures that actual machine (what a
calibration run on a real machine does) and stores its models under hash(nominal + variation), never under the
nominal key; `run` uses the nominal models unless `--model-dir` names these.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from tqdm import tqdm

from compensator_node.identify import SIGNALS, IdentificationSettings
from compensator_node.model_store import SCHEDULE_Y_M, model_dir_for, schedule_timing_path
from compensator_node.sensor_timing import save_timings
from hybridpos.cli_options import add_config_options, config_from_args
from hybridpos.contract import AXES
from hybridpos.errors import BadInputError
from hybridpos.model_cache import Job, identify_jobs, identify_timings, schedule_jobs


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("identify", help="identify per-axis models for kalman_acc / kalman_current",
                       description="Excite each axis with smoothed steps at PRBS times around a constant velocity, "
                                   "identify a discrete model (PO-MOESP + prediction-error refinement; "
                                   "tcp_true stands in for the external measuring system), validate it on a "
                                   "different signal and store it with its metadata.")
    p.add_argument("--axis", choices=(*AXES, "all"), default="all", help="axis to identify (default: all)")
    p.add_argument("--signal", choices=SIGNALS, default="acc",
                   help="second measurement: acc (accelerometer) or current (drive current − Stribeck fit)")
    p.add_argument("--at-y-m", type=float, help="Y slide position for the identification, m (default: 0 m; "
                                                "models for scheduling are stored per position)")
    p.add_argument("--schedule", action="store_true",
                   help="identify the set for the scheduled strategies: all axes at y = "
                        f"{', '.join(f'{y:g}' for y in SCHEDULE_Y_M)} m and the sensor timing (only what is missing)")
    p.add_argument("--timing-out", type=Path, metavar="FILE",
                   help="identify only the sensor timing (delay, bandwidth per axis) into FILE (YAML)")
    p.add_argument("--model-dir", type=Path, help="output directory (default: the cache for this plant config)")
    p.add_argument("--jobs", type=int, help="worker processes, one model each at a time (default: one per core)")
    p.add_argument("--report-dir", type=Path, default=Path("reports") / "identify",
                   help="figures and index of the identified models (default: reports/identify)")
    add_config_options(p)
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    config = config_from_args(args)
    if args.at_y_m is not None:
        low, high = config.travel.y_m
        if not low < args.at_y_m < high:
            raise BadInputError(f"--at-y-m {args.at_y_m} is outside the y travel ({low:g}, {high:g}) m")
    axes = AXES if args.axis == "all" else (args.axis,)
    started = time.perf_counter()
    if sum(bool(x) for x in (args.schedule, args.timing_out, args.at_y_m is not None)) > 1:
        raise BadInputError("--schedule, --timing-out and --at-y-m exclude each other")
    if args.timing_out:
        timings = identify_timings(config, args.signal, axes)
        save_timings(args.timing_out, args.signal, timings, note=f"plant {config.identification_hash()}")
        for axis, t in timings.items():
            print(f"{axis}: delay {t.delay_s * 1e6:7.1f} µs  bandwidth {t.bandwidth_hz:8.1f} Hz  "
                  f"lag {t.lag_s * 1e6:7.1f} µs  (fit residual {t.residual_rms:.3g})")
        print(f"sensor timing of {args.signal} in {time.perf_counter() - started:.1f} s: {args.timing_out}")
        return 0
    if args.schedule and args.axis != "all":
        raise BadInputError("--schedule identifies every axis: leave out --axis")
    jobs = (schedule_jobs(config, args.signal, model_dir=args.model_dir) if args.schedule
            else [Job(args.signal, axis, args.at_y_m, IdentificationSettings()) for axis in axes])
    timings = (args.signal,) if args.schedule and not schedule_timing_path(
        model_dir_for(config, args.model_dir), args.signal).is_file() else ()
    with tqdm(total=sum(len(job.fits()) for job in jobs), unit="model", desc=f"identify {args.signal}",
              dynamic_ncols=True) as bar:
        rows = identify_jobs(config, jobs, model_dir=args.model_dir, timings=timings, progress=bar.write,
                             done=lambda _row: bar.update(), workers=args.jobs)
    if config.identification_hash() != config.config_hash() and args.model_dir is None:
        print(f"the scenario's machine differs from the nominal one: its models are stored under "
              f"{config.identification_hash()} (nominal + variation), not the nominal key {config.config_hash()}; "
              f"`run` uses them only with --model-dir {model_dir_for(config, None)}")
    for row in rows:
        if row.stribeck is not None:
            print(f"  {row.axis}: Stribeck fit: {row.stribeck}")
    print(f"identified {len(rows)} axis model(s) for signal {args.signal} in {time.perf_counter() - started:.1f} s")
    print("axis  order  validation fit % (NRMSE)            file")
    for row in rows:
        fits = "  ".join(f"{k} {v:6.2f}" for k, v in row.fit_percent.items())
        print(f"{row.axis:<5} {row.order:>5}  {fits:<34} {row.path}")
    if rows:
        from hybridpos.identify_report import write_report

        for line in write_report(rows, args.report_dir):
            print(line)
        print(f"report: {args.report_dir / 'index.md'} (Bode plots, runs and fits per model)")
    return 0
