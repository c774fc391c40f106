"""The table of strategies (DESIGN §5): name → builder, in the way Klipper lists its INPUT_SHAPERS.

Only the compensator node and the tools that run strategies import this module; the strategy modules import
the base types of compensator_node.strategy and never this table.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from compensator_node.adaptive import KalmanAccAdaptive, KalmanAdaptive, KalmanCurrentAdaptive, make_adaptive
from compensator_node.frequency_split import FrequencySplit, NoCompensation
from compensator_node.input_shaper import InputShaper, make_input_shaper
from compensator_node.kalman_strategy import KalmanAcc, KalmanCurrent, KalmanTuning
from compensator_node.model_store import SCHEDULE_Y_M, load_axis_models, model_dir_for
from compensator_node.precompensation import Precompensated, ScannerInverse
from compensator_node.scheduled import KalmanAccScheduled, KalmanCurrentScheduled, make_scheduled
from compensator_node.statespace import model_stem, read_model_metadata
from compensator_node.strategy import SettingsError, Strategy, StrategySettings
from hybridpos.config import MachineConfig
from hybridpos.contract import AXES

Builder = Callable[[StrategySettings, MachineConfig, np.ndarray], Strategy]


def _kalman(cls: type[KalmanAcc] | type[KalmanCurrent]) -> Builder:
    def build(settings: StrategySettings, config: MachineConfig, start_m: np.ndarray) -> Strategy:
        models = load_axis_models(config, cls.signal, Path(settings.model_dir) if settings.model_dir else None)
        return cls(config, models, max_hold_cycles=settings.max_hold_cycles, tuning=KalmanTuning.of(settings))

    return build


def _adaptive(cls: type[KalmanAdaptive]) -> Builder:
    def build(settings: StrategySettings, config: MachineConfig, start_m: np.ndarray) -> Strategy:
        models = load_axis_models(config, cls.signal, Path(settings.model_dir) if settings.model_dir else None)
        return make_adaptive(settings, config, models, cls)

    return build


def _shaper(kind: str) -> Builder:
    def build(settings: StrategySettings, config: MachineConfig, start_m: np.ndarray) -> InputShaper:
        models = load_axis_models(config, "acc", Path(settings.model_dir) if settings.model_dir else None)
        return make_input_shaper(kind, models, config.timing.control_period_s)

    return build


STRATEGIES: dict[str, Builder] = {
    "none": lambda settings, config, start_m: NoCompensation(),
    "frequency_split": lambda settings, config, start_m: FrequencySplit(settings, start_m),
    "kalman_acc": _kalman(KalmanAcc),
    "kalman_current": _kalman(KalmanCurrent),
    "kalman_acc_scheduled": lambda settings, config, start_m: make_scheduled(settings, config, KalmanAccScheduled),
    "kalman_current_scheduled": lambda settings, config, start_m: make_scheduled(settings, config,
                                                                                 KalmanCurrentScheduled),
    "kalman_acc_adaptive": _adaptive(KalmanAccAdaptive),
    "kalman_current_adaptive": _adaptive(KalmanCurrentAdaptive),
    "input_shaper_zv": _shaper("zv"),
    "input_shaper_ei": _shaper("ei"),
}
STRATEGY_NAMES: tuple[str, ...] = tuple(STRATEGIES)
KALMAN_SIGNALS: dict[str, str] = {"kalman_acc": "acc", "kalman_current": "current",
                                  "kalman_acc_scheduled": "acc", "kalman_current_scheduled": "current",
                                  "kalman_acc_adaptive": "acc", "kalman_current_adaptive": "current"}  # + a tuning
MODEL_SIGNALS: dict[str, str] = {**KALMAN_SIGNALS, "input_shaper_zv": "acc",
                                 "input_shaper_ei": "acc"}  # shapers: the acc models' mode
SCHEDULED = ("kalman_acc_scheduled", "kalman_current_scheduled")


def models_metadata(settings: StrategySettings, config: MachineConfig) -> dict[str, str]:
    """Which models a run's strategy uses (bag metadata, both engines): their directory and the plant
    configuration(s) they were identified on (each file's `plant_config_hash`); empty without models."""
    signal = MODEL_SIGNALS.get(settings.strategy)
    if signal is None:
        return {}
    directory = model_dir_for(config, Path(settings.model_dir) if settings.model_dir else None)
    grid: tuple[float | None, ...] = (tuple(settings.schedule_y_m) or SCHEDULE_Y_M) if settings.strategy in SCHEDULED \
        else (None,)
    hashes = {str(read_model_metadata(directory / model_stem(a, signal, y)).get("plant_config_hash", "missing"))
              for a in AXES for y in grid}
    return {"models_dir": str(directory), "models_plant_config_hash": ",".join(sorted(hashes))}


def validate(settings: StrategySettings, config: MachineConfig) -> StrategySettings:
    """Every check a setting needs before a run: a known strategy, bounds that depend on the machine."""
    if settings.strategy not in STRATEGIES:
        raise SettingsError(f"'strategy' = {settings.strategy!r} is not one of {', '.join(STRATEGY_NAMES)}")
    if settings.scanner_precompensation:
        ScannerInverse(config.scanner)  # refuses a scanner without dynamics to invert
    return settings.check_for_period(config.timing.control_period_s)


def make_strategy(settings: StrategySettings, config: MachineConfig,
                  start_position_m: np.ndarray | None = None) -> Strategy:
    """The strategy named in `settings`, wrapped in the scanner pre-compensation when that is on."""
    validate(settings, config)
    start = np.zeros(3) if start_position_m is None else np.asarray(start_position_m, dtype=float)
    strategy = STRATEGIES[settings.strategy](settings, config, start)
    return _wrapped(strategy, settings, config)


def _wrapped(strategy: Strategy, settings: StrategySettings, config: MachineConfig) -> Strategy:
    if settings.scanner_precompensation:
        return Precompensated(strategy, ScannerInverse(config.scanner))
    return strategy


def retune(strategy: Strategy, settings: StrategySettings, config: MachineConfig) -> Strategy:
    """The running `strategy` under new live settings (strategy.LIVE_SETTINGS), from its next cycle on: the
    same object retuned, with the scanner pre-compensation put on or taken off. `settings` differs from the
    run's only in live settings (validated here like a run's)."""
    validate(settings, config)
    inner = strategy.inner if isinstance(strategy, Precompensated) else strategy
    inner.retune(settings)
    return _wrapped(inner, settings, config)
