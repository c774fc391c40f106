"""Identification excitation as axis PVA command sequences (ROS-free).

An excitation moves one axis at a constant velocity v0 > 0 (so friction keeps its sign) and adds position
steps of height h (down, up, down, …), each smoothed by the quintic smoothstep S(s) = 10 s³ − 15 s⁴ + 6 s⁵ over t_r:

    p(t) = p_start + ramp(t) + Σ_j h_j S((t − t_j) / t_r),

with exact derivatives, so every sample is a consistent (p, v, a). ramp(t) accelerates from rest to v0 and
back with the same smoothstep in velocity. A step adds at most 1.875 h/t_r of velocity and 5.774 h/t_r² of
acceleration (the maxima of S′, S″). Step times (`step_times`): random dwell times from a seed (a smoothed
PRBS, for identification) or equal dwell times (a different signal, for validation). Samples are at t_k = k T;
segment k is [t_k, t_k+1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybridpos.pva import Pva, PvaSegment

_S1_MAX, _S2_MAX = 1.875, 10.0 / np.sqrt(3.0)  # max S′ and S″ on [0, 1]


def _smoothstep(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """S, S′, S″ of the quintic smoothstep, clamped outside [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return (s**3 * (10 - 15 * s + 6 * s * s), 30 * s * s * (1 - s) ** 2, 60 * s * (1 - s) * (1 - 2 * s))


@dataclass(frozen=True)
class AxisProfile:
    """One axis' command samples at t_k = k T: position, velocity, acceleration (N+1 samples)."""

    period_s: float
    p_m: np.ndarray
    v_m_s: np.ndarray
    a_m_s2: np.ndarray
    excitation: slice  # the samples of the step sequence (after the ramp and settling)

    @property
    def cycles(self) -> int:
        return len(self.p_m) - 1

    def segment(self, k: int, axis: int, rest_m: np.ndarray) -> PvaSegment:
        """The 3-axis command for [t_k, t_k+1]: this axis moves, the others rest at `rest_m`."""
        ends = []
        for i in (k, k + 1):
            p, v, a = np.array(rest_m, dtype=float), np.zeros(3), np.zeros(3)
            p[axis], v[axis], a[axis] = self.p_m[i], self.v_m_s[i], self.a_m_s2[i]
            ends.append(Pva(p, v, a))
        return PvaSegment(round(k * self.period_s * 1e9), self.period_s, ends[0], ends[1])


def step_times(duration_s: float, dwell_s: tuple[float, float], seed: int | None) -> np.ndarray:
    """Switching times in [0, duration): random dwells in [dwell_min, dwell_max] (seed) or equal (None)."""
    rng = None if seed is None else np.random.default_rng(seed)
    times: list[float] = []
    t = 0.0
    while True:
        t += (dwell_s[0] + dwell_s[1]) / 2 if rng is None else rng.uniform(*dwell_s)
        if t >= duration_s:
            return np.array(times)
        times.append(t)


def _ramp(t: np.ndarray, velocity_m_s: float, t_up_s: float, t_down_s: float,
          ramp_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Displacement, velocity, acceleration of: rest → smoothstep to v at t_up → smoothstep to rest at t_down."""
    up, down = _smoothstep((t - t_up_s) / ramp_s), _smoothstep((t - t_down_s) / ramp_s)
    p = velocity_m_s * ramp_s * (_integral((t - t_up_s) / ramp_s) - _integral((t - t_down_s) / ramp_s))
    return p, velocity_m_s * (up[0] - down[0]), velocity_m_s * (up[1] - down[1]) / ramp_s


def _integral(s: np.ndarray) -> np.ndarray:
    """∫₀ˢ S(σ) dσ for the clamped smoothstep (continues linearly after s = 1)."""
    c = np.clip(s, 0.0, 1.0)
    return np.asarray(c**4 * (2.5 - 3 * c + c * c) + np.maximum(s - 1.0, 0.0), dtype=float)


def axis_excitation(period_s: float, start_m: float, velocity_m_s: float, step_m: float, rise_s: float,
                    ramp_s: float, settle_s: float, duration_s: float, dwell_s: tuple[float, float],
                    seed: int | None) -> AxisProfile:
    """Rest → ramp to v0 → settle → steps for `duration_s` → settle → ramp to rest (see module doc)."""
    if not 0 <= _S1_MAX * step_m / rise_s / velocity_m_s < 1:
        raise ValueError(f"steps of {step_m} m over {rise_s} s reverse the velocity {velocity_m_s} m/s")
    t_steps = settle_s + ramp_s + settle_s
    total = t_steps + duration_s + rise_s + settle_s + ramp_s + settle_s
    t = np.arange(round(total / period_s) + 1) * period_s
    p, v, a = _ramp(t, velocity_m_s, settle_s, total - settle_s - ramp_s, ramp_s)
    p = p + start_m
    for j, tj in enumerate(step_times(duration_s, dwell_s, seed)):
        s, s1, s2 = _smoothstep((t - t_steps - tj) / rise_s)
        height = -step_m if j % 2 == 0 else step_m  # between the levels 0 and −h relative to the ramp
        p, v, a = p + height * s, v + height * s1 / rise_s, a + height * s2 / rise_s**2
    first, last = round(t_steps / period_s), round((t_steps + duration_s) / period_s)
    return AxisProfile(period_s, p, v, a, slice(first, last))


def step_height_for(acceleration_m_s2: float, rise_s: float) -> float:
    """The step height whose smoothed step peaks at `acceleration_m_s2`."""
    return float(acceleration_m_s2 * rise_s**2 / _S2_MAX)


def constant_velocity_run(period_s: float, start_m: float, velocity_m_s: float, acceleration_m_s2: float,
                          hold_s: float, rest_s: float) -> AxisProfile:
    """Rest → smooth ramp to v (signed, peak acceleration as given) → hold → ramp to rest; `excitation` = the hold."""
    ramp = max(abs(velocity_m_s) * _S1_MAX / acceleration_m_s2, 4 * period_s)
    total = rest_s + ramp + hold_s + ramp + rest_s
    t = np.arange(round(total / period_s) + 1) * period_s
    p, v, a = _ramp(t, velocity_m_s, rest_s, rest_s + ramp + hold_s, ramp)
    hold = slice(round((rest_s + ramp) / period_s), round((rest_s + ramp + hold_s) / period_s))
    return AxisProfile(period_s, p + start_m, v, a, hold)
