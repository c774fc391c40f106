"""`none` and `frequency_split` (DESIGN §5): strategies that use the path alone (ROS-free)."""

from __future__ import annotations

import numpy as np

from compensator_node.lowpass import LowPass
from compensator_node.strategy import PathOnly, SensorFrame, StrategySettings
from hybridpos.pva import PvaSegment


class NoCompensation(PathOnly):
    """`none`: the axes get the path, the scanner stays at zero."""

    name = "none"

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        return setpoint, PvaSegment.hold(setpoint.t0_ns, setpoint.duration_s, np.zeros(3))


class FrequencySplit(PathOnly):
    """`frequency_split`: causal per-axis low-pass of the path to the axes, path − filtered to the scanner.

    The filter integrates the path's quintic Hermite exactly over each period (compensator_node.lowpass), so
    axis command + scanner command = path at both ends of every period.
    """

    name = "frequency_split"

    def __init__(self, settings: StrategySettings, start_position_m: np.ndarray) -> None:
        self._filter = LowPass(settings.filter_order, settings.cutoff_frequency_hz, start_position_m)

    def retune(self, settings: StrategySettings) -> None:
        """A new order or cut-off from the next period on, the filter going on from its output (LowPass.retuned)."""
        self._filter = self._filter.retuned(settings.filter_order, settings.cutoff_frequency_hz)

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        return self._filter.split(setpoint)
