"""Causal per-axis low-pass filter of a PVA path, integrated exactly over each control period.

Continuous filter in state-space form ẋ = A x + B u, y = C x (unit DC gain), applied to each axis:
  order 1:  Y/U = ω / (s + ω)                     (ω = 2π f_c)
  order 2:  Y/U = ω² / (s² + √2 ω s + ω²)          (Butterworth)
Over one period the input u(τ) is the quintic Hermite of the setpoint, so
  x(T) = e^{AT} x(0) + ∫₀ᵀ e^{A(T−τ)} B u(τ) dτ,
evaluated with 8-point Gauss–Legendre quadrature (exact to rounding for this smooth integrand).
Output PVA: y = Cx, ẏ = C ẋ, ÿ = C(A ẋ + B u̇).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from hybridpos.errors import BadInputError
from hybridpos.pva import Pva, PvaSegment

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)


def _state_space(order: int, cutoff_frequency_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    w = 2 * np.pi * cutoff_frequency_hz
    if order == 1:
        return np.array([[-w]]), np.array([w]), np.array([1.0])
    if order == 2:
        return np.array([[0.0, 1.0], [-w * w, -np.sqrt(2) * w]]), np.array([0.0, w * w]), np.array([1.0, 0.0])
    raise BadInputError(f"filter_order = {order} is not supported (allowed: 1, 2)")


class LowPass:
    """Filters a 3-axis PVA path period by period; the state starts at rest at `start_position_m`."""

    def __init__(self, order: int, cutoff_frequency_hz: float, start_position_m: np.ndarray) -> None:
        if not cutoff_frequency_hz > 0.0:
            raise BadInputError(f"cutoff_frequency_hz = {cutoff_frequency_hz} must be > 0")
        self.A, self.B, self.C = _state_space(order, cutoff_frequency_hz)
        n = len(self.B)
        # state (n, 3): one column per axis, at rest at the start position (DC gain 1)
        x_rest = -np.linalg.solve(self.A, self.B)
        self._x = np.outer(x_rest, np.asarray(start_position_m, dtype=float))
        self._period_s = -1.0
        self._n = n

    def _prepare(self, T: float) -> None:
        self._period_s = T
        self._Phi = expm(self.A * T)
        tau = 0.5 * T * (_GL_NODES + 1.0)
        self._tau = tau
        # weights W_i = (T/2) w_i e^{A(T−τ_i)} B, shape (8, n)
        self._W = np.array([0.5 * T * w * expm(self.A * (T - t)) @ self.B for t, w in zip(tau, _GL_WEIGHTS)])

    def _output(self, x: np.ndarray, u: Pva) -> Pva:
        xdot = self.A @ x + np.outer(self.B, u.p)
        xddot = self.A @ xdot + np.outer(self.B, u.v)
        return Pva(self.C @ x, self.C @ xdot, self.C @ xddot)

    def step(self, path: PvaSegment) -> PvaSegment:
        """The filtered PVA over the period of `path`; advances the state to its end."""
        if path.duration_s != self._period_s:
            self._prepare(path.duration_s)
        u = path.positions(self._tau)  # (8, 3)
        x0 = self._x
        x1 = self._Phi @ x0 + self._W.T @ u
        self._x = x1
        return PvaSegment(path.t0_ns, path.duration_s, self._output(x0, path.start), self._output(x1, path.end))
