"""Injected sensor faults (DESIGN §10), ROS-free: they change what a sensor reports, never the plant.

A fault acts on one axis of one signal (linear_scale, accelerometer, drive_current) on the samples stamped
t_k ∈ [s, e), s = `start_s`, e = s + `duration_s` (no duration: to the end). With y the reading the sensor
model gives (noise and quantisation included) and v the fault's `value` (SI):

    nan     y = NaN
    stuck   y = y(t_s), the first affected sample's reading, held
    bias    y = y + v
    drift   y = y + v (t_k − s)
    spike   y = y + v on the first affected sample only
    gain    y = (1 + v) y
    delay   y = y(t_k − v), v a whole number of control periods (before t_0: the reading at t_0, the machine
            having stood still)

The linear scale's velocity follows its position as a derivative would: NaN with it, 0 while stuck, + v while
drifting, × (1 + v) with the gain, delayed with it; a bias or a spike leaves it alone. Several faults on one
signal act in list order. The plant's own state, the drives' feedback and tcp_true never see a fault.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hybridpos.config import Fault
from hybridpos.contract import AXES, seconds_to_ns

SENSOR_SIGNALS = ("linear_scale", "accelerometer", "drive_current")


@dataclass(frozen=True, slots=True)
class SensorReadings:
    """The sensor readings of one sample stamped t_k, per axis x, y, z."""

    scale_position_m: np.ndarray
    scale_velocity_m_s: np.ndarray
    specific_force_m_s2: np.ndarray
    drive_current_a: np.ndarray


class _ActiveFault:
    """One fault with its state: the held reading (stuck), whether the spike fired, the delay line."""

    def __init__(self, fault: Fault, period_ns: int) -> None:
        self.fault, self.axis = fault, AXES.index(fault.axis)
        self.start_ns = seconds_to_ns(fault.start_s)
        self.end_ns = None if fault.duration_s is None else self.start_ns + seconds_to_ns(fault.duration_s)
        self.value = 0.0 if fault.value is None else float(fault.value)
        self.held: tuple[float, float] | None = None
        self.spiked = False
        self.delay_cycles = round(seconds_to_ns(self.value) / period_ns) if fault.kind == "delay" else 0  # whole
        self.history: deque[tuple[float, float]] = deque(maxlen=self.delay_cycles + 1)

    def active(self, t_ns: int) -> bool:
        return self.start_ns <= t_ns and (self.end_ns is None or t_ns < self.end_ns)

    def apply(self, t_ns: int, y: float, dy: float) -> tuple[float, float]:
        """(reading, its derivative) at t_k; the derivative matters for the scale's velocity only."""
        kind, v = self.fault.kind, self.value
        if kind == "delay":
            if not self.history:  # the machine stood still before t_0: the first reading stands for it
                self.history.extend([(y, dy)] * (self.delay_cycles + 1))
            self.history.append((y, dy))
        if not self.active(t_ns):
            return y, dy
        if kind == "nan":
            return np.nan, np.nan
        if kind == "stuck":
            if self.held is None:
                self.held = (y, 0.0)
            return self.held
        if kind == "bias":
            return y + v, dy
        if kind == "drift":
            return y + v * (t_ns - self.start_ns) * 1e-9, dy + v
        if kind == "spike":
            if self.spiked:
                return y, dy
            self.spiked = True
            return y + v, dy
        if kind == "gain":
            return (1.0 + v) * y, (1.0 + v) * dy
        if kind == "delay":
            return self.history[0]
        raise ValueError(f"unknown fault kind {kind!r}")


class SensorFaults:
    """The sensor faults of one run, applied sample by sample in stamp order."""

    def __init__(self, faults: Sequence[Fault], control_period_ns: int) -> None:
        self._faults = [_ActiveFault(f, control_period_ns) for f in faults if f.signal in SENSOR_SIGNALS]

    def __bool__(self) -> bool:
        return bool(self._faults)

    def apply(self, t_ns: int, readings: SensorReadings) -> SensorReadings:
        """The readings as the faulty sensors report them at t_k (new arrays; the inputs are not changed)."""
        if not self._faults:
            return readings
        pos, vel = readings.scale_position_m.copy(), readings.scale_velocity_m_s.copy()
        acc, cur = readings.specific_force_m_s2.copy(), readings.drive_current_a.copy()
        for f in self._faults:
            j, signal = f.axis, f.fault.signal
            if signal == "linear_scale":
                pos[j], vel[j] = f.apply(t_ns, float(pos[j]), float(vel[j]))
            else:
                values = acc if signal == "accelerometer" else cur
                values[j] = f.apply(t_ns, float(values[j]), 0.0)[0]
        return SensorReadings(pos, vel, acc, cur)
