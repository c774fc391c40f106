"""`input_shaper_zv`, `input_shaper_ei` (DESIGN §5): what practitioners use against residual vibration, as a
baseline. The axes get the path convolved with an input shaper tuned to the axis' structural mode, the scanner
gets 0 (ROS-free).

A shaper is impulses A_i at delays T_i (Σ A_i = 1); the shaped command is p_s(t) = Σ_i A_i p*(t − T_i), with
velocity and acceleration the same sums of the path's, p*(t) the setpoint's quintic Hermite (DESIGN §3) and the
path at rest at its start before the first stamp. The shaper is causal: the strategy sees one setpoint per cycle
and no look-ahead, so the axes lag the path by Σ A_i T_i and round its corners (the path deviation it costs).
Shapers (Singer & Seering's ZV, Singhose's extra-insensitive EI with its curve fits, as Klipper's
klippy/extras/shaper_defs.py defines them; written here from those formulas), for the mode's natural frequency
f and damping ratio ζ, damped period t_d = 1 / (f √(1 − ζ²)):
    ZV  K = exp(−ζπ / √(1 − ζ²)),  A = (1, K) / (1 + K),  T = (0, t_d / 2);
    EI  vibration tolerance V = 5 %: A1, A3 and T2 / t_d from the curve fits in V and ζ, A2 = 1 − A1 − A3,
        T = (0, T2, t_d).
ZV cancels the mode exactly at f and is sensitive to a frequency error; EI accepts up to V of the vibration at f
and keeps it below V over a wider band. Frequency and damping are those of the identified model's first structural
mode (compensator_node.mode_family.structural_modes; reference x: 15.9 Hz, ζ 0.078); an axis without one gets the
path unshaped.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from compensator_node.mode_family import structural_modes
from compensator_node.statespace import StateSpaceModel
from compensator_node.strategy import PathOnly, SensorFrame
from hybridpos.contract import NS_PER_S
from hybridpos.pva import Pva, PvaSegment

EI_VIBRATION_TOLERANCE = 0.05


def zv_shaper(frequency_hz: float, damping_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, T) of the zero-vibration shaper."""
    root = math.sqrt(1.0 - damping_ratio**2)
    K = math.exp(-damping_ratio * math.pi / root)
    t_d = 1.0 / (frequency_hz * root)
    return np.array([1.0, K]) / (1.0 + K), np.array([0.0, 0.5 * t_d])


def ei_shaper(frequency_hz: float, damping_ratio: float, vibration_tolerance: float = EI_VIBRATION_TOLERANCE,
              ) -> tuple[np.ndarray, np.ndarray]:
    """(A, T) of the extra-insensitive shaper (Singhose's curve fits in V and ζ)."""
    V, z = vibration_tolerance, damping_ratio
    t_d = 1.0 / (frequency_hz * math.sqrt(1.0 - z**2))
    a1 = 0.24968 + 0.24961 * V + (0.80008 + 1.23328 * V) * z + (0.49599 + 3.17316 * V) * z**2
    a3 = 0.25149 + 0.21474 * V + (-0.83249 + 1.41498 * V) * z + (0.85181 - 4.90094 * V) * z**2
    t2 = 0.4999 + (0.46159 + 8.57843 * V) * V * z + (4.26169 - 108.644 * V) * V * z**2 \
        + (1.75601 + 336.989 * V) * V * z**3
    A = np.array([a1, 1.0 - a1 - a3, a3])
    return A / A.sum(), np.array([0.0, t2 * t_d, t_d])


SHAPERS = {"zv": zv_shaper, "ei": ei_shaper}


def residual_vibration(A: np.ndarray, T: np.ndarray, frequency_hz: float, damping_ratio: float) -> float:
    """Residual vibration of a mode (f, ζ) after the shaper, relative to an unshaped step (Singer & Seering)."""
    w = 2 * math.pi * frequency_hz
    wd = w * math.sqrt(1.0 - damping_ratio**2)
    decay = np.exp(damping_ratio * w * (T - T[-1]))
    return float(np.hypot(np.sum(A * decay * np.cos(wd * T)), np.sum(A * decay * np.sin(wd * T))))


class InputShaper(PathOnly):
    """The shaped path to the axes, 0 to the scanner; `shapers` maps axis index → (A, T)."""

    def __init__(self, name: str, shapers: dict[int, tuple[np.ndarray, np.ndarray]], period_s: float) -> None:
        self.name, self.shapers, self.period_s = name, shapers, period_s
        longest = max((float(T[-1]) for _, T in shapers.values()), default=0.0)
        self._history: deque[PvaSegment] = deque(maxlen=math.ceil(longest / period_s) + 2)
        self._rest: np.ndarray | None = None

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        if self._rest is None:
            self._rest = np.asarray(setpoint.start.p, dtype=float)
        self._history.append(setpoint)
        end_ns = setpoint.t0_ns + round(setpoint.duration_s * NS_PER_S)
        axes = PvaSegment(setpoint.t0_ns, setpoint.duration_s, self._shaped(setpoint.t0_ns, setpoint.start),
                          self._shaped(end_ns, setpoint.end))
        return axes, PvaSegment.hold(setpoint.t0_ns, setpoint.duration_s, np.zeros(3))

    def _shaped(self, t_ns: int, now: Pva) -> Pva:
        """Σ A_i p*(t − T_i) at t (integer ns, so a cycle's end and the next one's start are the same sum)."""
        p, v, a = (np.array(x, dtype=float) for x in (now.p, now.v, now.a))
        for axis, (A, T) in self.shapers.items():
            p[axis] = v[axis] = a[axis] = 0.0
            for weight, delay in zip(A, T):
                pi, vi, ai = self._path_at(t_ns, delay, axis) if delay > 0 else (now.p[axis], now.v[axis],
                                                                                 now.a[axis])
                p[axis] += weight * pi
                v[axis] += weight * vi
                a[axis] += weight * ai
        return Pva(p, v, a)

    def _path_at(self, t_ns: int, delay_s: float, axis: int) -> tuple[float, float, float]:
        """p*, v*, a* of one axis at t − delay (at rest at the start before the first stamp)."""
        first = self._history[0]
        k = math.floor(((t_ns - first.t0_ns) / NS_PER_S - delay_s) / self.period_s)
        if k < 0:  # the history reaches back the longest delay: only before the run's first stamp
            assert self._rest is not None
            return float(self._rest[axis]), 0.0, 0.0
        segment = self._history[min(k, len(self._history) - 1)]
        tau = min(max((t_ns - segment.t0_ns) / NS_PER_S - delay_s, 0.0), segment.duration_s)
        p, v, a = segment.sample(np.array([tau]))
        return float(p[0, axis]), float(v[0, axis]), float(a[0, axis])


def make_input_shaper(kind: str, models: dict[int, StateSpaceModel], period_s: float) -> InputShaper:
    """The shaper `kind` ('zv', 'ei') on every axis whose identified model has a structural mode."""
    shapers = {}
    for axis, model in models.items():
        modes = structural_modes(model)
        if modes:
            shapers[axis] = SHAPERS[kind](*modes[0])
    return InputShaper(f"input_shaper_{kind}", shapers, period_s)
