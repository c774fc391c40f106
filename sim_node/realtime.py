"""Realtime mode's bookkeeping (ROS-free; wall time passed in): when each cycle is due, misses, lag.

Cycle k (the sensors stamped t_k) is due at wall time w_0 + k·T, w_0 being when the loop closed (the first
command, stamped t_0, came in: the graph is up). At that moment
the plant integrates [t_k−1, t_k] with the compensator's command stamped t_k−1; a command that has not
arrived by then is a *deadline miss* (the axes hold the end of the latest command, as a drive does when its
setpoint stream stops). A cycle that goes out later than its due time *lags* by floor(late / T) cycles: the
emulation is behind the wall clock. A run whose largest lag exceeds `max_lag_cycles` fell behind and is
reported so (`verdict`), never as a clean result.
"""

from __future__ import annotations

import math

import numpy as np

from hybridpos.diagnostics import ERROR, OK, WARN


class RealtimePacer:
    """Due times, deadline misses and lag of the cycles of one realtime run."""

    def __init__(self, period_s: float, max_lag_cycles: int) -> None:
        self.period_s = period_s
        self.max_lag_cycles = max_lag_cycles
        self.start_s: float | None = None
        self.cycles = 0  # cycles integrated (t_1 onwards)
        self.misses = 0
        self.lag_cycles = 0  # of the latest cycle
        self.max_lag_seen = 0
        self._late_s: list[float] = []

    def start(self, now_s: float) -> None:
        """The loop closed at `now_s` (cycle 0's command is in)."""
        self.start_s = now_s

    def due(self, k: int, now_s: float) -> bool:
        """Whether cycle k is due at `now_s` (never before start)."""
        return self.start_s is not None and now_s >= self.start_s + k * self.period_s

    def record(self, k: int, now_s: float, command_on_time: bool) -> None:
        """Cycle k goes out at `now_s`; its command (stamped t_k−1) was there in time or not."""
        assert self.start_s is not None
        late_s = max(now_s - (self.start_s + k * self.period_s), 0.0)
        self._late_s.append(late_s)
        self.cycles += 1
        self.misses += not command_on_time
        self.lag_cycles = math.floor(late_s / self.period_s)
        self.max_lag_seen = max(self.max_lag_seen, self.lag_cycles)

    @property
    def fell_behind(self) -> bool:
        return self.max_lag_seen > self.max_lag_cycles

    def verdict(self) -> tuple[int, str]:
        """(diagnostic level, message): ERROR when the run fell behind, WARN on misses, else OK."""
        if self.fell_behind:
            return ERROR, (f"fell behind the wall clock: lag up to {self.max_lag_seen} cycles > max_lag_cycles "
                           f"{self.max_lag_cycles}; {self.misses} of {self.cycles} commands missed their deadline")
        if self.misses:
            return WARN, f"{self.misses} of {self.cycles} commands missed their deadline (held)"
        return OK, f"kept up: {self.cycles} cycles, no deadline missed"

    def summary(self) -> dict[str, str]:
        """The figures as diagnostic values: cycles, misses, lag (cycles), lateness p50/p99/max (ms)."""
        late_ms = 1e3 * np.array(self._late_s or [0.0])
        return {"cycles": str(self.cycles), "deadline_misses": str(self.misses),
                "miss_percent": f"{100 * self.misses / max(self.cycles, 1):.2f}",
                "lag_cycles": str(self.lag_cycles), "max_lag_cycles_seen": str(self.max_lag_seen),
                "max_lag_cycles": str(self.max_lag_cycles),
                "late_p50_ms": f"{np.percentile(late_ms, 50):.3f}", "late_p99_ms": f"{np.percentile(late_ms, 99):.3f}",
                "late_max_ms": f"{late_ms.max():.3f}"}
