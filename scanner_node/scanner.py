"""The scanner core (ROS-free): field-limited deflection and the TCP sum at every fine time.

`ideal` mode (the paper): massless and infinitely fast; the realised deflection is the commanded one,
interpolated with the quintic Hermite of the two-point PVA command at every `scanner_period_s`, clamped to
the field ±`field_half_width_m` per axis. TCP = tcp_true + deflection at the fine times of tcp_true.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybridpos.config import MachineConfig
from hybridpos.pva import PvaSegment


@dataclass(frozen=True, slots=True)
class ScannerOutput:
    state_m: np.ndarray  # (3,) realised deflection at t_k
    tcp_actual_m: np.ndarray  # (n, 3) at the fine times of tcp_true
    saturated_time_s: float  # time within (t_k−1, t_k] spent at the field limit
    commanded_peak_m: np.ndarray  # (3,) largest |commanded deflection| in the period


class Scanner:
    """Steps the scanner over (t_k−1, t_k] under the command for [t_k−1, t_k] (None at k = 0: at rest)."""

    def __init__(self, config: MachineConfig) -> None:
        self.field_half_width_m = np.array(config.scanner.field_half_width_m)
        self.period_s = config.timing.control_period_s
        steps = config.timing.scanner_steps_per_cycle
        self._dt = self.period_s / steps
        self._tau = self._dt * np.arange(1, steps + 1)  # scanner steps in (t_k−1, t_k]

    def step(self, command: PvaSegment | None, tcp_time_s: np.ndarray, tcp_true_m: np.ndarray) -> ScannerOutput:
        """`tcp_time_s` are the fine times relative to t_k, in (−T, 0]."""
        if command is None:
            zero = np.zeros(3)
            return ScannerOutput(zero, tcp_true_m.copy(), 0.0, zero)
        limit = self.field_half_width_m
        commanded = command.positions(self._tau)
        saturated = np.any(np.abs(commanded) > limit, axis=1)
        deflection = np.clip(command.positions(tcp_time_s + self.period_s), -limit, limit)
        state = np.clip(commanded[-1], -limit, limit)
        return ScannerOutput(state, tcp_true_m + deflection, float(np.count_nonzero(saturated)) * self._dt,
                             np.max(np.abs(commanded), axis=0))
