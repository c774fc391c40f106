"""A known linear reference system for tests and benchmarks: two masses on a spring with a PD drive.

Drive carriage m1 (linear scale x1) and TCP mass m2 (accelerometer, TCP position x2), coupled by a spring c
and damper d; the drive force is F = k_p (r − x1) − k_v ẋ1 + F_d, with r the commanded position (input) and
F_d a force disturbance acting on m1 like the friction does:

    m1 ẍ1 = k_p (r − x1) − k_v ẋ1 − c (x1 − x2) − d (ẋ1 − ẋ2) + F_d
    m2 ẍ2 = c (x1 − x2) + d (ẋ1 − ẋ2)

State (x1, ẋ1, x2, ẋ2), outputs (x1, ẍ2, x2), discretised with a zero-order hold on r and F_d.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import cont2discrete

from compensator_node.statespace import StateSpaceModel


@dataclass(frozen=True)
class TwoMassSystem:
    """The discrete model (input r) and the discrete disturbance column for F_d (per newton)."""

    model: StateSpaceModel
    disturbance_b: np.ndarray  # (4,) B column of F_d
    disturbance_d: np.ndarray  # (3,) D column of F_d (the accelerometer is driven only through the state)


def two_mass_drive(period_s: float = 1e-3, m1_kg: float = 600.0, m2_kg: float = 150.0,
                   spring_n_m: float = 1.2e7, damper_n_s_m: float = 2.0e3, kp_n_m: float = 6.0e6,
                   kv_n_s_m: float = 6.0e4) -> TwoMassSystem:
    c, d = spring_n_m, damper_n_s_m
    a_cont = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-(kp_n_m + c) / m1_kg, -(kv_n_s_m + d) / m1_kg, c / m1_kg, d / m1_kg],
        [0.0, 0.0, 0.0, 1.0],
        [c / m2_kg, d / m2_kg, -c / m2_kg, -d / m2_kg],
    ])
    b_cont = np.array([[0.0, 0.0], [kp_n_m / m1_kg, 1.0 / m1_kg], [0.0, 0.0], [0.0, 0.0]])
    c_cont = np.array([[1.0, 0.0, 0.0, 0.0], a_cont[3], [0.0, 0.0, 1.0, 0.0]])
    A, B, C, D, _ = cont2discrete((a_cont, b_cont, c_cont, np.zeros((3, 2))), period_s, method="zoh")
    model = StateSpaceModel(A, B[:, :1], C, D[:, :1], period_s, ("r",), ("lin", "acc", "tcp"))
    return TwoMassSystem(model, B[:, 1], D[:, 1])
