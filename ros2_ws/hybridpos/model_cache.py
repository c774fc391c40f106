"""The model cache (DESIGN §5): identified models per axis and signal, keyed by the plant config hash
(`identification_hash`: the nominal `config_hash`, or nominal + variation for `identify --scenario` on a
varied machine, DESIGN §10).

`identify_jobs` runs the identification of some models (`Job`; `schedule_jobs` for what the schedule lacks) and
stores the files (used by `hybridpos identify`), on a process pool: one job per worker at a time, each on a fresh
plant, one BLAS thread per worker. The centre model of an axis and the schedule's y = 0 model come from the same
runs (identification.identify_axis_fits), so one job stores both. `ensure_models` is what `run` does without
`--model-dir`: use the cache, and identify first what is missing (`ensure_all` for several strategies at once).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from threadpoolctl import threadpool_limits

from compensator_node.identify import AxisIdentification, IdentificationSettings
from compensator_node.model_store import SCHEDULE_Y_M, load_axis_model, model_dir_for, schedule_timing_path
from compensator_node.registry import MODEL_SIGNALS, SCHEDULED
from compensator_node.sensor_timing import SensorTiming, save_timings
from compensator_node.statespace import ModelFileError, model_stem, read_model, save_model
from hybridpos.config import MachineConfig
from hybridpos.contract import AXES
from hybridpos.identification import identify_axis_fits, identify_sensor_timing
from sim_node.plant import Plant

SIGNAL_OF_STRATEGY = MODEL_SIGNALS
SCHEDULED_STRATEGIES = SCHEDULED


@dataclass(frozen=True)
class IdentifiedAxis:
    axis: str
    order: int
    fit_percent: dict[str, float]
    path: Path
    stribeck: dict[str, float] | None
    signal: str
    at_y_m: float | None
    result: AxisIdentification  # the model with its runs' records (hybridpos.identify_report plots them)


# PEM off: on the reference plant it changed the validation fit by < 0.05 % on x and y (it takes minutes)
SCHEDULE_IDENTIFICATION = IdentificationSettings(velocity_dc_from_both_runs=True, refine_pem=False)
SCHEDULE_FLAGS = ("velocity_dc_constrained",)  # metadata a grid model must carry
CENTRE_Y_M = 0.0  # the schedule's grid point whose runs are the centre model's (identified together with it)


@dataclass(frozen=True)
class Job:
    """One model to identify: `axis` for `signal` at `at_y_m` (None: the centre model, which stores the schedule's
    y = 0 model as well, from the same runs), with `settings`."""

    signal: str
    axis: str
    at_y_m: float | None
    settings: IdentificationSettings

    def fits(self) -> list[tuple[IdentificationSettings, float | None]]:
        """(settings, y the model is stored at) of every model the job stores."""
        together = self.at_y_m is None and self.settings == IdentificationSettings()
        return [(self.settings, self.at_y_m)] + ([(SCHEDULE_IDENTIFICATION, CENTRE_Y_M)] if together else [])


def _run_job(config: MachineConfig, job: Job, directory: Path) -> list[IdentifiedAxis]:
    """Identify one job on a fresh plant and store its model(s) (in a worker process)."""
    fits = job.fits()
    results = identify_axis_fits(Plant(config), config, AXES.index(job.axis), job.signal, fits, job.at_y_m)
    rows = []
    for (_, at_y_m), result in zip(fits, results):
        path = save_model(result.model, directory, model_stem(job.axis, job.signal, at_y_m))
        rows.append(IdentifiedAxis(job.axis, result.model.order, result.fit_percent, path,
                                   None if result.stribeck is None else result.stribeck.as_dict(), job.signal,
                                   at_y_m, result))
    return rows


def _run_timing(config: MachineConfig, signal: str, axis: str) -> SensorTiming:
    return identify_sensor_timing(Plant(config), config, AXES.index(axis), signal)


def _single_threaded_blas() -> None:
    """Worker initializer: one BLAS thread per worker process (the pool already fills the cores)."""
    threadpool_limits(1)


def default_workers() -> int:
    """Worker processes of the identification pool: one per core."""
    return os.cpu_count() or 1


def identify_jobs(config: MachineConfig, jobs: Sequence[Job], *, model_dir: Path | None = None,
                  timings: Sequence[str] = (), progress: Callable[[str], None] = print,
                  done: Callable[[IdentifiedAxis], None] = lambda row: None,
                  workers: int | None = None) -> list[IdentifiedAxis]:
    """Identify `jobs` and the sensor timing of each signal in `timings` on a process pool (`workers`, default one
    per core; each job on a fresh plant), store the files; `done` after each model, one progress line each."""
    directory = model_dir_for(config, model_dir)
    rows: list[IdentifiedAxis] = []
    measured: dict[str, dict[str, SensorTiming]] = {signal: {} for signal in timings}
    context = multiprocessing.get_context("fork")  # workers start in ms with the compiled plant loaded
    with ProcessPoolExecutor(max_workers=workers or default_workers(), mp_context=context,
                             initializer=_single_threaded_blas) as pool:
        # the longest first (current: friction runs; away from the centre: a Y move), timings last
        ordered = sorted(jobs, key=lambda j: (j.signal != "current", j.at_y_m is None))
        futures = {pool.submit(_run_job, config, job, directory): job for job in ordered}
        futures.update({pool.submit(_run_timing, config, signal, axis): (signal, axis)
                        for signal in timings for axis in AXES})
        for future in as_completed(futures):
            what = futures[future]
            if isinstance(what, Job):
                for row in future.result():
                    rows.append(row)
                    fits = ", ".join(f"{k} {v:.2f} %" for k, v in row.fit_percent.items())
                    y = "" if row.at_y_m is None else f" y = {row.at_y_m:+.3f} m"
                    progress(f"{row.signal} {row.axis}{y}: order {row.order}, validation fit {fits}")
                    done(row)
            else:
                signal, axis = what
                measured[signal][axis] = future.result()
                if len(measured[signal]) == len(AXES):
                    save_timings(schedule_timing_path(directory, signal), signal,
                                 {a: measured[signal][a] for a in AXES},
                                 note="the sensor timing the models in this directory were identified with")
                    progress(f"sensor timing of {signal}: stored")
    return rows


def unusable_axes(config: MachineConfig, signal: str, model_dir: Path | None = None,
                  at_y_m: float | None = None, require: Sequence[str] = ()) -> dict[str, str]:
    """Axes whose model for `signal` is absent or unusable in the cache (or lacks a `require`d metadata flag),
    each with the reason."""
    directory = model_dir_for(config, model_dir)
    unusable = {}
    for axis in AXES:
        try:
            model = load_axis_model(directory, config, axis, signal, at_y_m)
        except ModelFileError as exc:
            unusable[axis] = str(exc)
            continue
        lacking = [flag for flag in require if not model.metadata.get(flag)]
        if lacking:
            unusable[axis] = f"{directory / model_stem(axis, signal, at_y_m)}.npz: made without {', '.join(lacking)}"
    return unusable


def missing_axes(config: MachineConfig, signal: str, model_dir: Path | None = None,
                 at_y_m: float | None = None, require: Sequence[str] = ()) -> list[str]:
    """The axes of `unusable_axes`."""
    return list(unusable_axes(config, signal, model_dir, at_y_m, require))


def schedule_jobs(config: MachineConfig, signal: str, grid_m: Sequence[float] = SCHEDULE_Y_M,
                  model_dir: Path | None = None) -> list[Job]:
    """The jobs for the grid models the cache lacks. A lacking y = 0 model comes with its centre model (same runs)
    when that is lacking too."""
    centre_missing = set(missing_axes(config, signal, model_dir))
    jobs = []
    for y in grid_m:
        for axis in missing_axes(config, signal, model_dir, at_y_m=y, require=SCHEDULE_FLAGS):
            together = y == CENTRE_Y_M and axis in centre_missing
            jobs.append(Job(signal, axis, None, IdentificationSettings()) if together
                        else Job(signal, axis, y, SCHEDULE_IDENTIFICATION))
    return jobs


def identify_timings(config: MachineConfig, signal: str, axes: Sequence[str] = AXES) -> dict[str, SensorTiming]:
    """Per-axis delay and bandwidth of the second measurement (each axis on a fresh plant)."""
    return {a: identify_sensor_timing(Plant(config), config, AXES.index(a), signal) for a in axes}


def copy_model(directory: Path, source_stem: str, target_stem: str, target_dir: Path | None = None,
               **metadata: object) -> Path:
    """Store the model `source_stem` of `directory` again as `target_stem` (in `target_dir`, default the same),
    with metadata items replaced (and a new checksum)."""
    model = read_model(directory / f"{source_stem}.npz")
    return save_model(model.with_metadata(**metadata), directory if target_dir is None else target_dir, target_stem)


def ensure_models(config: MachineConfig, strategy: str, progress: Callable[[str], None] = print) -> None:
    """For a Kalman strategy run without --model-dir: identify into the cache what it lacks (`ensure_all`)."""
    ensure_all(config, [strategy], progress)


def ensure_all(config: MachineConfig, strategies: Sequence[str], progress: Callable[[str], None] = print,
               workers: int | None = None) -> list[IdentifiedAxis]:
    """What the strategies lack in the cache, identified first in one process pool, saying so.

    The run's compensator uses the models of the nominal machine (DESIGN §10), so those are identified, also
    when `config` carries a scenario's variation."""
    config = config.controller_view()
    jobs: dict[tuple[str, str, float | None], Job] = {}
    timings: list[str] = []
    directory = model_dir_for(config, None)
    for strategy in strategies:
        signal = SIGNAL_OF_STRATEGY.get(strategy)
        if signal is None:
            continue
        if strategy in SCHEDULED_STRATEGIES:
            missing = schedule_jobs(config, signal)
            if not schedule_timing_path(directory, signal).is_file() and signal not in timings:
                timings.append(signal)
            if missing or signal in timings:
                progress(f"the cache lacks part of the {signal} schedule (y = "
                         f"{', '.join(f'{y:g}' for y in SCHEDULE_Y_M)} m) of plant {config.config_hash()}: "
                         f"identifying first (hybridpos identify --schedule --signal {signal}) into {directory}")
        else:
            unusable = unusable_axes(config, signal)
            missing = [Job(signal, axis, None, IdentificationSettings()) for axis in unusable]
            if unusable:
                progress(f"no usable cached {signal} model for axis {', '.join(unusable)} of plant "
                         f"{config.config_hash()}: identifying first (hybridpos identify --signal {signal}) into "
                         f"{directory}")
            for reason in unusable.values():
                if "model file not found" not in reason:
                    progress(f"  {reason}")
        jobs.update({(j.signal, j.axis, j.at_y_m): j for j in missing})
    if not jobs and not timings:
        return []
    return identify_jobs(config, list(jobs.values()), timings=timings, progress=progress, workers=workers)
