"""The model cache (DESIGN §5): identified models per axis and signal, keyed by the plant config hash
(`identification_hash`: the nominal `config_hash`, or nominal + variation for `identify --scenario` on a
varied machine, DESIGN §10).

`identify_models` runs the identification for some axes and stores the files (used by `hybridpos identify`);
`ensure_models` is what `run` does without `--model-dir`: use the cache, and identify first what is missing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from compensator_node.identify import AxisIdentification, IdentificationSettings
from compensator_node.model_store import SCHEDULE_Y_M, load_axis_model, model_dir_for, schedule_timing_path
from compensator_node.registry import MODEL_SIGNALS, SCHEDULED
from compensator_node.sensor_timing import SensorTiming, save_timings
from compensator_node.statespace import ModelFileError, model_stem, read_model, save_model
from hybridpos.config import MachineConfig
from hybridpos.contract import AXES
from hybridpos.identification import identify_axis, identify_sensor_timing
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


def identify_models(config: MachineConfig, signal: str, axes: Sequence[str] = AXES, *, model_dir: Path | None = None,
                    at_y_m: float | None = None, progress: Callable[[str], None] = print,
                    settings: IdentificationSettings = IdentificationSettings(),
                    done: Callable[[IdentifiedAxis], None] = lambda row: None) -> list[IdentifiedAxis]:
    """Identify and store the models of `axes` for `signal` (each on a fresh plant); `done` after each axis."""
    directory = model_dir_for(config, model_dir)
    rows = []
    for name in axes:
        result = identify_axis(Plant(config), config, AXES.index(name), signal, settings, at_y_m=at_y_m,
                               progress=progress)
        path = save_model(result.model, directory, model_stem(name, signal, at_y_m))
        rows.append(IdentifiedAxis(name, result.model.order, result.fit_percent, path,
                                   None if result.stribeck is None else result.stribeck.as_dict(), signal, at_y_m,
                                   result))
        done(rows[-1])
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


# PEM off: on the reference plant it changed the validation fit by < 0.05 % on x and y (it takes minutes)
SCHEDULE_IDENTIFICATION = IdentificationSettings(velocity_dc_from_both_runs=True, refine_pem=False)
SCHEDULE_FLAGS = ("velocity_dc_constrained",)  # metadata a grid model must carry


def identify_schedule(config: MachineConfig, signal: str, grid_m: Sequence[float] = SCHEDULE_Y_M, *,
                      model_dir: Path | None = None, progress: Callable[[str], None] = print,
                      done: Callable[[IdentifiedAxis], None] = lambda row: None) -> list[IdentifiedAxis]:
    """Identify the models of every axis at every grid y that the cache lacks, and the sensor timing.

    Grid models are identified with the v column's DC gain from both runs (SCHEDULE_IDENTIFICATION), so the
    centre model of the fixed strategies (made without) is not reused for y = 0."""
    directory = model_dir_for(config, model_dir)
    rows = []
    for y in grid_m:
        todo = missing_axes(config, signal, model_dir, at_y_m=y, require=SCHEDULE_FLAGS)
        if todo:
            progress(f"schedule y = {y:+.3f} m: identifying axis {', '.join(todo)} for signal {signal}")
            rows += identify_models(config, signal, todo, model_dir=model_dir, at_y_m=y, progress=progress,
                                    settings=SCHEDULE_IDENTIFICATION, done=done)
    timing_path = schedule_timing_path(directory, signal)
    if not timing_path.is_file():
        progress(f"sensor timing of {signal}: identifying (short excitation per axis)")
        save_timings(timing_path, signal, identify_timings(config, signal),
                     note="the sensor timing the models in this directory were identified with")
    return rows


def identify_timings(config: MachineConfig, signal: str, axes: Sequence[str] = AXES) -> dict[str, SensorTiming]:
    """Per-axis delay and bandwidth of the second measurement (each axis on a fresh plant)."""
    return {a: identify_sensor_timing(Plant(config), config, AXES.index(a), signal) for a in axes}


def copy_model(directory: Path, source_stem: str, target_stem: str, target_dir: Path | None = None,
               **metadata: object) -> Path:
    """Store the model `source_stem` of `directory` again as `target_stem` (in `target_dir`, default the same),
    with metadata items replaced (and a new checksum)."""
    model = read_model(directory / f"{source_stem}.npz")
    return save_model(model.with_metadata(**metadata), directory if target_dir is None else target_dir, target_stem)


def missing_schedule(config: MachineConfig, signal: str, model_dir: Path | None = None,
                     grid_m: Sequence[float] = SCHEDULE_Y_M) -> list[tuple[float, str]]:
    """(y, axis) of the grid models absent or unusable, plus (nan, 'timing') if the timing file is absent."""
    missing = [(y, a) for y in grid_m
               for a in missing_axes(config, signal, model_dir, at_y_m=y, require=SCHEDULE_FLAGS)]
    if not schedule_timing_path(model_dir_for(config, model_dir), signal).is_file():
        missing.append((float("nan"), "timing"))
    return missing


def ensure_models(config: MachineConfig, strategy: str, progress: Callable[[str], None] = print) -> None:
    """For a Kalman strategy run without --model-dir: identify into the cache what it lacks, saying so.

    The run's compensator uses the models of the nominal machine (DESIGN §10), so those are identified, also
    when `config` carries a scenario's variation."""
    config = config.controller_view()
    signal = SIGNAL_OF_STRATEGY.get(strategy)
    if signal is None:
        return
    if strategy in SCHEDULED_STRATEGIES:
        if missing_schedule(config, signal):
            progress(f"the cache lacks part of the {signal} schedule (y = {', '.join(f'{y:g}' for y in SCHEDULE_Y_M)}"
                     f" m) of plant {config.config_hash()}: identifying first (hybridpos identify --schedule "
                     f"--signal {signal}) into {model_dir_for(config, None)}")
            identify_schedule(config, signal, progress=progress)
        return
    unusable = unusable_axes(config, signal)
    if unusable:
        progress(f"no usable cached {signal} model for axis {', '.join(unusable)} of plant {config.config_hash()}: "
                 f"identifying first (hybridpos identify --signal {signal}) into {model_dir_for(config, None)}")
        for reason in unusable.values():
            if "model file not found" not in reason:
                progress(f"  {reason}")
        identify_models(config, signal, list(unusable), progress=progress)
