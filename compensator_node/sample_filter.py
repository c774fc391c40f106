"""A causal IIR filter run one sample at a time (second-order sections, direct form II transposed), ROS-free."""

from __future__ import annotations

import math

from scipy.signal import butter, sosfilt_zi


class SampleLowPass:
    """Butterworth low-pass of `order` at `cutoff_hz`; `step(x)` filters one sample. It starts at rest at its first
    input (the steady state for a constant input), so a reading's offset at the start is no transient."""

    def __init__(self, order: int, cutoff_hz: float, period_s: float) -> None:
        sos = butter(order, cutoff_hz, fs=1.0 / period_s, output="sos")
        self._sections = [tuple(float(c) for c in section) for section in sos]
        self._zi_unit = [(float(z[0]), float(z[1])) for z in sosfilt_zi(sos)]
        self._z: list[list[float]] = []
        self.value = math.nan

    def step(self, x: float) -> float:
        if not self._z:
            self._z = [[x * z0, x * z1] for z0, z1 in self._zi_unit]
        for (b0, b1, b2, _, a1, a2), z in zip(self._sections, self._z):
            y = b0 * x + z[0]
            z[0] = b1 * x - a1 * y + z[1]
            z[1] = b2 * x - a2 * y
            x = y
        self.value = x
        return x
