"""Causal per-axis low-pass filter of a PVA path, integrated exactly over each control period.

Continuous filter in state-space form ẋ = A x + B u, y = C x (unit DC gain), applied to each axis:
  order 1:  Y/U = ω / (s + ω)                     (ω = 2π f_c)
  order 2:  Y/U = ω² / (s² + √2 ω s + ω²)          (Butterworth)
Over one period the input u(τ) is the quintic Hermite of the setpoint, so
  x(T) = e^{AT} x(0) + ∫₀ᵀ e^{A(T−τ)} B u(τ) dτ,
evaluated with 8-point Gauss–Legendre quadrature (exact to rounding for this smooth integrand).
Output PVA: y = Cx, ẏ = C ẋ, ÿ = C(A ẋ + B u̇). One period of the three axes is one compiled call (numba).
"""

from __future__ import annotations

import numba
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
        self._u_end = np.asarray(start_position_m, dtype=float)  # the input at the end of the last period
        self._x = np.outer(x_rest, self._u_end)
        self._period_s = -1.0
        self._n = n

    def retuned(self, order: int, cutoff_frequency_hz: float) -> LowPass:
        """A filter of another order or cut-off that goes on from this one's output at the end of the last
        period: the same position, and the same velocity where the new filter has a velocity state (order 2;
        both realisations hold (y, ẏ) as their state, so order 1 keeps y and takes ẏ = ω (u − y))."""
        new = LowPass(order, cutoff_frequency_hz, self._u_end)
        y = self.C @ self._x
        ydot = self.C @ (self.A @ self._x + np.outer(self.B, self._u_end))
        new._x = np.vstack([y, ydot])[:new._n].copy()
        return new

    def _prepare(self, T: float) -> None:
        self._period_s = T
        self._Phi = expm(self.A * T)
        tau = 0.5 * T * (_GL_NODES + 1.0)
        self._tau = tau
        # weights W_i = (T/2) w_i e^{A(T−τ_i)} B, shape (8, n)
        self._W = np.array([0.5 * T * w * expm(self.A * (T - t)) @ self.B for t, w in zip(tau, _GL_WEIGHTS)])

    def split(self, path: PvaSegment) -> tuple[PvaSegment, PvaSegment]:
        """(filtered, path − filtered) over the period of `path`; advances the state to its end."""
        if path.duration_s != self._period_s:
            self._prepare(path.duration_s)
        ends = np.array([path.start.p, path.start.v, path.start.a, path.end.p, path.end.v, path.end.a])
        out = _filter_period(ends, path.duration_s, self._tau, self._Phi, self._W, self.A, self.B, self.C, self._x)
        self._u_end = path.end.p
        t0, T = path.t0_ns, path.duration_s
        return (PvaSegment(t0, T, Pva(out[0], out[1], out[2]), Pva(out[3], out[4], out[5])),
                PvaSegment(t0, T, Pva(out[6], out[7], out[8]), Pva(out[9], out[10], out[11])))


@numba.njit(cache=True, nogil=True)
def _mat_vec(m: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = m x, each row summed into 0.0 column by column (no BLAS call for these 1×1 and 2×2 products)."""
    for r in range(m.shape[0]):
        acc = 0.0
        for q in range(m.shape[1]):
            acc += m[r, q] * x[q]
        out[r] = acc


@numba.njit(cache=True, nogil=True)
def _dot(a: np.ndarray, b: np.ndarray) -> float:
    acc = 0.0
    for q in range(a.shape[0]):
        acc += a[q] * b[q]
    return acc


@numba.njit(cache=True, nogil=True)
def _filter_period(ends: np.ndarray, T: float, tau: np.ndarray, phi: np.ndarray, w: np.ndarray, a: np.ndarray,
                   b: np.ndarray, c: np.ndarray, x: np.ndarray) -> np.ndarray:
    """One period per axis (one column each): u(τ_i) from the quintic Hermite of `ends` (p0, v0, a0, p1, v1, a1
    rows, as PvaSegment.coefficients), x ← Φ x + Σ_i W_i u(τ_i) in place, and the output PVA at both ends
    (rows p, v, a at the start, then at the end): y = Cx, ẏ = C(Ax + Bp), ÿ = C(A ẋ + Bv). Rows 6-11: ends − the
    output (the scanner's share)."""
    n = x.shape[0]
    out = np.empty((12, ends.shape[1]))
    x0, x1, xdot, xddot = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for j in range(ends.shape[1]):
        p0, v0, a0, p1, v1, a1 = ends[0, j], ends[1, j], ends[2, j], ends[3, j], ends[4, j], ends[5, j]
        dp = p1 - p0
        c3 = (20 * dp - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T * T) / (2 * T * T * T)
        c4 = (-30 * dp + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T * T) / (2 * T * T * T * T)
        c5 = (12 * dp - 6 * (v1 + v0) * T + (a1 - a0) * T * T) / (2 * T * T * T * T * T)
        for r in range(n):
            x0[r] = x[r, j]
        _mat_vec(phi, x0, x1)
        for i in range(tau.shape[0]):
            t = tau[i]
            u = p0 + t * (v0 + t * (a0 / 2 + t * (c3 + t * (c4 + t * c5))))
            for r in range(n):
                x1[r] += w[i, r] * u
        for r in range(n):
            x[r, j] = x1[r]
        for row, state, p, v in ((0, x0, p0, v0), (3, x1, p1, v1)):
            _mat_vec(a, state, xdot)
            for r in range(n):
                xdot[r] += b[r] * p
            _mat_vec(a, xdot, xddot)
            for r in range(n):
                xddot[r] += b[r] * v
            out[row, j] = _dot(c, state)
            out[row + 1, j] = _dot(c, xdot)
            out[row + 2, j] = _dot(c, xddot)
        for row in range(6):
            out[row + 6, j] = ends[row, j] - out[row, j]
    return out
