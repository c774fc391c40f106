"""The model cache (DESIGN §5): identified models per axis and signal, keyed by the plant config hash.

`identify_models` runs the identification for some axes and stores the files (used by `hybridpos identify`);
`ensure_models` is what `run` does without `--model-dir`: use the cache, and identify first what is missing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from compensator_node.identify import identify_axis
from compensator_node.statespace import ModelFileError, default_model_dir, load_model, model_stem, save_model
from hybridpos.config import MachineConfig
from hybridpos.contract import AXES

SIGNAL_OF_STRATEGY = {"kalman_acc": "acc", "kalman_current": "current"}


@dataclass(frozen=True)
class IdentifiedAxis:
    axis: str
    order: int
    fit_percent: dict[str, float]
    path: Path
    stribeck: dict[str, float] | None


def model_dir_for(config: MachineConfig, model_dir: Path | None) -> Path:
    return default_model_dir(config.config_hash()) if model_dir is None else model_dir


def identify_models(config: MachineConfig, signal: str, axes: Sequence[str] = AXES, *, model_dir: Path | None = None,
                    at_y_m: float | None = None, progress: Callable[[str], None] = print) -> list[IdentifiedAxis]:
    """Identify and store the models of `axes` for `signal` (each on a fresh plant)."""
    from sim_node.plant import Plant

    directory = model_dir_for(config, model_dir)
    rows = []
    for name in axes:
        result = identify_axis(Plant(config), config, AXES.index(name), signal, at_y_m=at_y_m, progress=progress)
        path = save_model(result.model, directory, model_stem(name, signal, at_y_m))
        rows.append(IdentifiedAxis(name, result.model.order, result.fit_percent, path,
                                   None if result.stribeck is None else result.stribeck.as_dict()))
    return rows


def missing_axes(config: MachineConfig, signal: str, model_dir: Path | None = None,
                 at_y_m: float | None = None) -> list[str]:
    """Axes whose model for `signal` is absent or unusable in the cache."""
    directory = model_dir_for(config, model_dir)
    missing = []
    for axis in AXES:
        try:
            load_model(directory / f"{model_stem(axis, signal, at_y_m)}.npz", period_s=config.timing.control_period_s,
                       axis=axis, signal=signal, config_hash=config.config_hash())
        except ModelFileError:
            missing.append(axis)
    return missing


def ensure_models(config: MachineConfig, strategy: str, progress: Callable[[str], None] = print) -> None:
    """For a Kalman strategy run without --model-dir: identify into the cache what it lacks, saying so."""
    signal = SIGNAL_OF_STRATEGY.get(strategy)
    if signal is None:
        return
    missing = missing_axes(config, signal)
    if missing:
        progress(f"no cached {signal} model for axis {', '.join(missing)} of plant {config.config_hash()}: "
                 f"identifying first (hybridpos identify --signal {signal}) into {model_dir_for(config, None)}")
        identify_models(config, signal, missing, progress=progress)
