"""Second-order galvo dynamics, discretised exactly for an input linear over each scanner step (ROS-free).

Per axis j, with ω_j = 2π f_j and damping ratio ζ_j:
    ẍ + 2ζω ẋ + ω² x = ω² u,   state s = (x, ẋ),   ṡ = A s + B u,   A = [[0, 1], [−ω², −2ζω]],  B = [0, ω²].
Over one step h with u linear from u_i to u_i+1 (first-order hold), the exact solution is
    s_i+1 = Φ s_i + Γ₁ u_i + Γ₂ (u_i+1 − u_i)/h,
    [Φ Γ₁ Γ₂] = the top rows of expm(h [[A, B, 0], [0, 0, 1], [0, 0, 0]])  (Van Loan's augmented exponential).
The hold's error on a smooth input is h² ü/8 (5e-10 m at 40 m/s² and h = 10 µs).
One control period of N steps is a linear map of (s_0, u_0 … u_N): the matrices are built once, so a period
costs a few small matrix products per axis instead of N Python steps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg import expm


def hold_step_matrices(omega_rad_s: float, zeta: float, h_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Φ (2, 2), Γ₁ (2,), Γ₂ (2,)) of one first-order-hold step of the module's equation."""
    m = np.zeros((4, 4))
    m[0, 1] = 1.0
    m[1, 0], m[1, 1], m[1, 2] = -omega_rad_s**2, -2.0 * zeta * omega_rad_s, omega_rad_s**2
    m[2, 3] = 1.0
    e = expm(m * h_s)
    return e[:2, :2], e[:2, 2], e[:2, 3]


class GalvoDynamics:
    """Three independent second-order axes stepped over one period of `steps` scanner steps of `h_s`."""

    def __init__(self, natural_frequency_hz: Sequence[float], damping_ratio: Sequence[float], h_s: float,
                 steps: int) -> None:
        self.steps = steps
        self._maps = [self._period_map(2.0 * np.pi * f, z, h_s, steps)
                      for f, z in zip(natural_frequency_hz, damping_ratio)]
        self.state = np.zeros((len(self._maps), 2))  # (x, ẋ) per axis

    @staticmethod
    def _period_map(omega: float, zeta: float, h_s: float, n: int) -> np.ndarray:
        """S (N+1, 2, 2 + N+1): s_i = S_i [s_0; u_0 … u_N] for i = 0 … N."""
        phi, g1, g2 = hold_step_matrices(omega, zeta, h_s)
        s = np.zeros((n + 1, 2, 2 + n + 1))
        s[0, :, :2] = np.eye(2)
        for i in range(n):
            s[i + 1] = phi @ s[i]
            s[i + 1, :, 2 + i] += g1 - g2 / h_s
            s[i + 1, :, 3 + i] += g2 / h_s
        return s

    def advance(self, u_m: np.ndarray) -> np.ndarray:
        """Positions x_0 … x_N (N+1, axes) under inputs u_0 … u_N (N+1, axes); the state moves to step N."""
        x = np.empty_like(u_m)
        for j, s in enumerate(self._maps):
            z = np.concatenate([self.state[j], u_m[:, j]])
            states = s @ z  # (N+1, 2)
            x[:, j] = states[:, 0]
            self.state[j] = states[-1]
        return x
