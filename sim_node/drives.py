"""Cascade drive control of the three axes, evaluated every physics step (ROS-free).

Per axis, with the quintic-Hermite command p*, v*, a* (DESIGN §3), scale position p and velocity v:
    v_ref = k_vff v* + K_v (p* − p)                            position loop, P
    e_v   = v_ref − v
    I    += (K_vp / T_n) e_v Δt,  |I| <= K_M I_max             velocity loop, PI (clamped integral)
    i_ref = clip((K_vp e_v + I + k_aff m a*) / K_M, ±I_max)      current limit
    i    += (1 − e^(−2π f_i Δt)) (i_ref − i)                    current loop, first order, exact for a held i_ref
and the motor force K_M i (MuJoCo actuator gear). m is the axis' rigid moving mass. All gains are stored
in current units (A per m, A per m/s). The per-step law runs in sim_node.cycle_kernel (compiled, on this
class's gain table and state); this class holds them.
"""

from __future__ import annotations

import math

import numpy as np

from hybridpos.config import Drives
from sim_node import cycle_kernel as k


def _lag(omega_dt: float) -> tuple[float, float]:
    """First-order lag over one step with the reference held: (end, mean) weights of (i_ref − i)."""
    end = 1.0 - math.exp(-omega_dt)
    return end, 1.0 - end / omega_dt


class CascadeDrives:
    """State (velocity-loop integral and motor current, A) and gains of the three axis drives."""

    def __init__(self, drives: Drives, masses_kg: tuple[float, float, float], dt_s: float) -> None:
        self.set_gains(drives, masses_kg, dt_s)
        self.state: np.ndarray = np.zeros((2, 3))  # rows cycle_kernel.INTEGRAL, CURRENT; one column per axis

    def set_gains(self, drives: Drives, masses_kg: tuple[float, float, float], dt_s: float) -> None:
        """Take the gains of `drives` (feed-forward masses `masses_kg`); the loops' state goes on."""
        axes = drives.axes()
        self.motor_constant_n_a = np.array([d.motor_constant_n_a for d in axes])
        self.current_limit_a = np.array([d.current_limit_a for d in axes])
        gains = np.zeros((3, 8))
        for row, d, m in zip(gains, axes, masses_kg):
            row[k.KV], row[k.VFF] = d.position_gain_1_s, d.velocity_feedforward
            row[k.KVP] = d.velocity_gain_n_s_m / d.motor_constant_n_a
            row[k.KI_DT] = d.velocity_gain_n_s_m / d.integral_time_s / d.motor_constant_n_a * dt_s
            row[k.ALPHA], row[k.MEAN] = _lag(2.0 * math.pi * d.current_bandwidth_hz * dt_s)
            row[k.LIMIT] = d.current_limit_a
            row[k.AFF] = d.acceleration_feedforward * m / d.motor_constant_n_a
        self.gains = gains

    @property
    def current_a(self) -> np.ndarray:
        """Motor currents i (A)."""
        return np.array(self.state[k.CURRENT])

    @property
    def integral_a(self) -> np.ndarray:
        """Velocity-loop integral I / K_M (A)."""
        return np.array(self.state[k.INTEGRAL])
