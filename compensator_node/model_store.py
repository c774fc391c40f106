"""Where the identified models of a plant configuration live and how a strategy loads them (ROS-free).

A model directory holds `axis_<a>_<signal>[_y<y>].npz/.yaml` pairs (compensator_node.statespace) and, for the
scheduled strategies, `sensor_timing_<signal>.yaml`. The default directory is the cache of the plant
configuration (`default_model_dir(config_hash)`); `hybridpos identify` fills it (hybridpos.model_cache).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from compensator_node.statespace import StateSpaceModel, default_model_dir, load_model, model_stem
from hybridpos.config import MachineConfig
from hybridpos.contract import AXES

SCHEDULE_Y_M = (-0.8, -0.4, 0.0, 0.4, 0.8)  # the default grid of `identify --schedule` (DESIGN §2: 10/50/90 %)
INPUT_NAMES = ("a_cmd", "v_cmd")  # of every axis model (compensator_node.identify)
OUTPUT_NAMES = {"acc": ("lin", "acc", "err"), "current": ("lin", "cur", "err")}  # per signal


def model_dir_for(config: MachineConfig, model_dir: Path | None) -> Path:
    """`model_dir`, or the cache of the machine `config` simulates (the nominal one on the controller side)."""
    return default_model_dir(config.identification_hash()) if model_dir is None else model_dir


def schedule_timing_path(directory: Path, signal: str) -> Path:
    """The sensor timing the schedule's models were identified with (compensator_node.sensor_timing)."""
    return directory / f"sensor_timing_{signal}.yaml"


def load_axis_models(config: MachineConfig, signal: str, model_dir: Path | None = None,
                     at_y_m: float | None = None) -> dict[int, StateSpaceModel]:
    """The x, y, z models for `signal` from `model_dir` (default: the cache of this plant configuration)."""
    directory = model_dir_for(config, model_dir)
    return {i: load_axis_model(directory, config, axis, signal, at_y_m) for i, axis in enumerate(AXES)}


def load_axis_model(directory: Path, config: MachineConfig, axis: str, signal: str,
                    at_y_m: float | None = None) -> StateSpaceModel:
    """One axis model for `signal` (made at `at_y_m`, None: the centre model) from `directory`, checked against
    this configuration and the inputs and outputs the Kalman strategies use (ModelFileError otherwise)."""
    return load_model(directory / f"{model_stem(axis, signal, at_y_m)}.npz", period_s=config.timing.control_period_s,
                      axis=axis, signal=signal, config_hash=config.identification_hash(), at_y_m=at_y_m,
                      inputs=INPUT_NAMES, outputs=OUTPUT_NAMES[signal])


def load_schedule(config: MachineConfig, signal: str, model_dir: Path | None = None,
                  grid_m: Sequence[float] | None = None) -> dict[float, dict[int, StateSpaceModel]]:
    """The grid models {y → {axis → model}}: by default every y of SCHEDULE_Y_M."""
    grid = SCHEDULE_Y_M if grid_m is None else tuple(grid_m)
    return {float(y): load_axis_models(config, signal, model_dir, at_y_m=float(y)) for y in grid}
