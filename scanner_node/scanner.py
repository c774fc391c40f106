"""The scanner core (ROS-free): field-limited deflection and the TCP sum at every fine time.

`ideal` mode (the paper): massless and infinitely fast; the realised deflection is the commanded one,
interpolated with the quintic Hermite of the two-point PVA command at every `scanner_period_s`, clamped to
the field ±`field_half_width_m` per axis. TCP = tcp_true + deflection at the fine times of tcp_true.

`dynamic` mode (a galvo head): per axis ẍ + 2ζω ẋ + ω² x = ω² u(t − τ), integrated exactly at every
`scanner_period_s` h (scanner_node.galvo) with u the quintic Hermite of the command, clamped to the field,
and τ the transport delay (the command of earlier cycles is kept for it; before the first command the
scanner rests at 0). The realised deflection x is clamped to the field as well (an overshoot stops at its
edge) and interpolated linearly from the h-grid to the fine times of tcp_true.
Saturation (both modes): time during which, on any axis, the command is beyond the field (or, dynamic, the
response is); `saturation_onsets` counts the entries into that state.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from hybridpos.config import MachineConfig
from hybridpos.contract import NS_PER_S
from hybridpos.pva import PvaSegment, positions_from_coefficients
from scanner_node.galvo import GalvoDynamics


@dataclass(frozen=True, slots=True)
class ScannerOutput:
    state_m: np.ndarray  # (3,) realised deflection at t_k
    tcp_actual_m: np.ndarray  # (n, 3) at the fine times of tcp_true
    saturated_time_s: float  # time within (t_k−1, t_k] spent at the field limit
    commanded_peak_m: np.ndarray  # (3,) largest |commanded deflection| in the period
    saturation_onsets: int = 0  # entries into saturation within (t_k−1, t_k]


class Scanner:
    """Steps the scanner over (t_k−1, t_k] under the command for [t_k−1, t_k] (None at k = 0: at rest)."""

    def __init__(self, config: MachineConfig) -> None:
        sc = config.scanner
        self.mode = sc.mode
        self.field_half_width_m = np.array(sc.field_half_width_m)
        self.period_s = config.timing.control_period_s
        steps = config.timing.scanner_steps_per_cycle
        self._dt = self.period_s / steps
        self._tau = self._dt * np.arange(1, steps + 1)  # scanner steps in (t_k−1, t_k]
        self._was_saturated = False
        if self.mode == "dynamic":
            self._period_ns = config.timing.control_period_ns
            self._grid_ns = round(self._dt * NS_PER_S) * np.arange(steps + 1)  # t_k−1 + i h, i = 0 … N
            self._delay_ns = round(sc.delay_s * NS_PER_S)
            self._history: deque[PvaSegment] = deque(maxlen=math.ceil(self._delay_ns / self._period_ns) + 2)
            self._galvo = GalvoDynamics(sc.natural_frequency_hz, sc.damping_ratio, self._dt, steps)

    def step(self, command: PvaSegment | None, tcp_time_s: np.ndarray, tcp_true_m: np.ndarray) -> ScannerOutput:
        """`tcp_time_s` are the fine times relative to t_k, in (−T, 0]."""
        if command is None:
            zero = np.zeros(3)
            return ScannerOutput(zero, tcp_true_m.copy(), 0.0, zero)
        if self.mode == "dynamic":
            return self._step_dynamic(command, tcp_time_s, tcp_true_m)
        limit = self.field_half_width_m
        c = command.coefficients()
        commanded = positions_from_coefficients(c, self._tau)
        saturated = np.any(np.abs(commanded) > limit, axis=1)
        deflection = np.clip(positions_from_coefficients(c, tcp_time_s + self.period_s), -limit, limit)
        state = np.clip(commanded[-1], -limit, limit)
        return ScannerOutput(state, tcp_true_m + deflection, float(np.count_nonzero(saturated)) * self._dt,
                             np.max(np.abs(commanded), axis=0), self._onsets(saturated))

    def _onsets(self, saturated: np.ndarray) -> int:
        """Entries into saturation in this period's steps, continuing the previous period's last step."""
        flags = np.concatenate([[self._was_saturated], saturated])
        self._was_saturated = bool(flags[-1])
        return int(np.count_nonzero(flags[1:] & ~flags[:-1]))

    def _delayed_command(self, command: PvaSegment) -> np.ndarray:
        """u(t − τ) at the grid t_k−1 + i h, i = 0 … N (N+1, 3): each time in (t_j, t_j+1] uses the command of
        cycle j (DESIGN §3); cycles before the first command are at rest at 0."""
        self._history.append(command)
        times_ns = command.t0_ns + self._grid_ns - self._delay_ns
        cycle_start_ns = (-((-times_ns) // self._period_ns) - 1) * self._period_ns  # t_j with t in (t_j, t_j+1]
        u = np.zeros((len(times_ns), 3))
        for seg in self._history:
            sel = cycle_start_ns == seg.t0_ns
            if sel.any():
                u[sel] = seg.positions((times_ns[sel] - seg.t0_ns) / NS_PER_S)
        return u

    def _step_dynamic(self, command: PvaSegment, tcp_time_s: np.ndarray, tcp_true_m: np.ndarray) -> ScannerOutput:
        limit = self.field_half_width_m
        wanted = self._delayed_command(command)
        x = self._galvo.advance(np.clip(wanted, -limit, limit))
        saturated = np.any((np.abs(wanted[1:]) > limit) | (np.abs(x[1:]) > limit), axis=1)
        realised = np.clip(x, -limit, limit)
        grid_s = self._grid_ns / NS_PER_S
        t_s = tcp_time_s + self.period_s
        deflection = np.column_stack([np.interp(t_s, grid_s, realised[:, j]) for j in range(3)])
        peak = np.max(np.abs(command.positions(self._tau)), axis=0)
        return ScannerOutput(realised[-1], tcp_true_m + deflection, float(np.count_nonzero(saturated)) * self._dt,
                             peak, self._onsets(saturated))
