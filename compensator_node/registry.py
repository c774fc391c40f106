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
from compensator_node.kalman_strategy import KalmanAcc, KalmanCurrent
from compensator_node.model_store import load_axis_models
from compensator_node.precompensation import Precompensated, ScannerInverse
from compensator_node.scheduled import KalmanAccScheduled, KalmanCurrentScheduled, make_scheduled
from compensator_node.strategy import SettingsError, Strategy, StrategySettings
from hybridpos.config import MachineConfig

Builder = Callable[[StrategySettings, MachineConfig, np.ndarray], Strategy]


def _kalman(cls: type[KalmanAcc] | type[KalmanCurrent]) -> Builder:
    def build(settings: StrategySettings, config: MachineConfig, start_m: np.ndarray) -> Strategy:
        models = load_axis_models(config, cls.signal, Path(settings.model_dir) if settings.model_dir else None)
        return cls(config, models, max_hold_cycles=settings.max_hold_cycles)

    return build


def _adaptive(cls: type[KalmanAdaptive]) -> Builder:
    def build(settings: StrategySettings, config: MachineConfig, start_m: np.ndarray) -> Strategy:
        models = load_axis_models(config, cls.signal, Path(settings.model_dir) if settings.model_dir else None)
        return make_adaptive(settings, config, models, cls)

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
}
STRATEGY_NAMES: tuple[str, ...] = tuple(STRATEGIES)


def validate(settings: StrategySettings, config: MachineConfig) -> StrategySettings:
    """Every check a setting needs before a run: a known strategy, bounds that depend on the machine."""
    if settings.strategy not in STRATEGIES:
        raise SettingsError(f"'strategy' = {settings.strategy!r} is not one of {', '.join(STRATEGY_NAMES)}")
    return settings.check_for_period(config.timing.control_period_s)


def make_strategy(settings: StrategySettings, config: MachineConfig,
                  start_position_m: np.ndarray | None = None) -> Strategy:
    """The strategy named in `settings`, wrapped in the scanner pre-compensation when that is on."""
    validate(settings, config)
    start = np.zeros(3) if start_position_m is None else np.asarray(start_position_m, dtype=float)
    strategy = STRATEGIES[settings.strategy](settings, config, start)
    if settings.scanner_precompensation:
        return Precompensated(strategy, ScannerInverse(config.scanner))
    return strategy
