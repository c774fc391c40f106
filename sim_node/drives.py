"""Cascade drive control of the three axes, evaluated every physics step (ROS-free).

Per axis, with the quintic-Hermite command p*, v*, a* (DESIGN §3), scale position p and velocity v:
    v_ref = k_vff v* + K_v (p* − p)                            position loop, P
    e_v   = v_ref − v
    I    += (K_vp / T_n) e_v Δt,  |I| <= K_M I_max             velocity loop, PI (clamped integral)
    i_ref = clip((K_vp e_v + I + k_aff m a*) / K_M, ±I_max)      current limit
    i    += (1 − e^(−2π f_i Δt)) (i_ref − i)                    current loop, first order, exact for a held i_ref
and the motor force K_M i (MuJoCo actuator gear). m is the axis' rigid moving mass. All gains are stored
in current units (A per m, A per m/s). The per-step update works on Python floats: for three axes that is
4x cheaper than numpy's per-call overhead, and it is the dominant Python cost of the plant.
"""

from __future__ import annotations

import math

import numpy as np

from hybridpos.config import Drives


def _lag(omega_dt: float) -> tuple[float, float]:
    """First-order lag over one step with the reference held: (end, mean) weights of (i_ref − i)."""
    end = 1.0 - math.exp(-omega_dt)
    return end, 1.0 - end / omega_dt


class CascadeDrives:
    """State (velocity-loop integral and motor current, A) and gains of the three axis drives."""

    def __init__(self, drives: Drives, masses_kg: tuple[float, float, float], dt_s: float) -> None:
        self.set_gains(drives, masses_kg, dt_s)
        self._applied = [0.0, 0.0, 0.0]
        self._integral = [0.0, 0.0, 0.0]
        self._current = [0.0, 0.0, 0.0]
        self._ref: list[list[float]] = []
        self._ff: list[list[float]] = []

    def set_gains(self, drives: Drives, masses_kg: tuple[float, float, float], dt_s: float) -> None:
        """Take the gains of `drives` (feed-forward masses `masses_kg`); the loops' state goes on."""
        axes = drives.axes()
        self.motor_constant_n_a = np.array([d.motor_constant_n_a for d in axes])
        self.current_limit_a = np.array([d.current_limit_a for d in axes])
        self._kv = np.array([d.position_gain_1_s for d in axes])
        self._vff = np.array([d.velocity_feedforward for d in axes])
        self._aff = np.array(
            [d.acceleration_feedforward * m / d.motor_constant_n_a for d, m in zip(axes, masses_kg)]
        )
        self._gains = [
            (
                d.position_gain_1_s,
                d.velocity_gain_n_s_m / d.motor_constant_n_a,
                d.velocity_gain_n_s_m / d.integral_time_s / d.motor_constant_n_a * dt_s,
                *_lag(2.0 * math.pi * d.current_bandwidth_hz * dt_s),
                d.current_limit_a,
            )
            for d in axes
        ]

    @property
    def current_a(self) -> np.ndarray:
        """Motor currents i (A)."""
        return np.array(self._current)

    @property
    def integral_a(self) -> np.ndarray:
        """Velocity-loop integral I / K_M (A)."""
        return np.array(self._integral)

    def prepare(self, p_m: np.ndarray, v_m_s: np.ndarray, a_m_s2: np.ndarray) -> None:
        """Take the command samples of one control period (n, 3): the feed-forward parts are precomputed."""
        self._ref = (self._vff * v_m_s + self._kv * p_m).tolist()
        self._ff = (self._aff * a_m_s2).tolist()

    def update(self, i: int, p_m: list[float], v_m_s: list[float]) -> list[float]:
        """Advance the loops one physics step at sample i with the measured p, v (3 floats); currents (A)."""
        integral, current = self._integral, self._current
        applied = self._applied
        for axis, (ref, ff, (kv, kvp, ki_dt, alpha, mean, limit)) in enumerate(
            zip(self._ref[i], self._ff[i], self._gains)
        ):
            e_v = ref - kv * p_m[axis] - v_m_s[axis]
            integ = min(max(integral[axis] + ki_dt * e_v, -limit), limit)
            integral[axis] = integ
            i_ref = min(max(kvp * e_v + integ + ff, -limit), limit)
            applied[axis] = current[axis] + mean * (i_ref - current[axis])
            current[axis] += alpha * (i_ref - current[axis])
        return applied
