"""Bumpless change of an estimate's source (DESIGN §10, graceful degradation), ROS-free.

When an axis' estimator changes the measurement rows it uses (a faulty sensor left out, or back in), its estimate
jumps. The scanner command must not step: at the switch, in cycle k_s, the offset δ = ê_k_s,previous − ê_k_s,new
between the end point of the last command and the new estimate is added and faded out over N = fade_s / T cycles
with a raised cosine,

    ê_out,j = ê_new,j + δ w(j − k_s),      w(i) = (1 + cos(π i / N)) / 2 for 0 <= i <= N, 0 after,

continuous in value and slope at both ends, so the command's central-difference velocities stay bounded.
"""

from __future__ import annotations

import math

import numpy as np

FADE_S = 0.02  # DESIGN §10: the scanner command fades within 20 ms


class Fade:
    """The fade of one axis' estimate: `apply` each cycle to (ê_k, ê_k+1, ê_k+2)."""

    def __init__(self, period_s: float, fade_s: float = FADE_S) -> None:
        self.cycles = max(1, round(fade_s / period_s))
        self._offset = 0.0
        self._age = self.cycles + 1  # cycles since the last switch
        self._last_end: float | None = None  # ê_k+1 of the previous cycle's output

    def _weight(self, i: int) -> float:
        return 0.5 * (1.0 + math.cos(math.pi * i / self.cycles)) if i <= self.cycles else 0.0

    @property
    def active(self) -> bool:
        return self._age <= self.cycles

    def apply(self, estimates: np.ndarray, switched: bool) -> np.ndarray:
        """(ê_k, ê_k+1, ê_k+2) as output; `switched`: the estimate changed its source in this cycle."""
        if switched and self._last_end is not None:
            self._offset, self._age = self._last_end - float(estimates[0]), 0
        out = np.asarray(estimates, dtype=float)
        if self.active:
            out = out + self._offset * np.array([self._weight(self._age + m) for m in range(len(out))])
        self._age += 1
        self._last_end = float(out[1])
        return out
