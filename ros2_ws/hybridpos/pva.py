"""Two-point PVA commands and their quintic Hermite interpolation (DESIGN §3).

A command published in cycle k covers [t_k, t_k+1]: positions, velocities and accelerations at both ends.
The receiver evaluates the unique quintic polynomial that matches all six at its own fine rate, so the
command is never held for a period.

With τ ∈ [0, T] and Δp = p1 − p0:
    p(τ) = p0 + v0 τ + a0 τ²/2 + c3 τ³ + c4 τ⁴ + c5 τ⁵
    c3 = (20 Δp − (8 v1 + 12 v0) T − (3 a0 − a1) T²) / (2 T³)
    c4 = (−30 Δp + (14 v1 + 16 v0) T + (3 a0 − 2 a1) T²) / (2 T⁴)
    c5 = (12 Δp − 6 (v1 + v0) T + (a1 − a0) T²) / (2 T⁵)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Pva:
    """Positions, velocities and accelerations of n joints at one instant (SI)."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray

    @staticmethod
    def rest(p: np.ndarray) -> Pva:
        p = np.asarray(p, dtype=float)
        return Pva(p.copy(), np.zeros_like(p), np.zeros_like(p))

    def __add__(self, other: Pva) -> Pva:
        return Pva(self.p + other.p, self.v + other.v, self.a + other.a)

    def __sub__(self, other: Pva) -> Pva:
        return Pva(self.p - other.p, self.v - other.v, self.a - other.a)

    def __neg__(self) -> Pva:
        return Pva(-self.p, -self.v, -self.a)


@dataclass(frozen=True, slots=True)
class PvaSegment:
    """A two-point PVA command: `start` at t0_ns, `end` at t0_ns + duration_s."""

    t0_ns: int
    duration_s: float
    start: Pva
    end: Pva

    def coefficients(self) -> np.ndarray:
        """Polynomial coefficients c0..c5, shape (6, n)."""
        T = self.duration_s
        p0, v0, a0 = self.start.p, self.start.v, self.start.a
        p1, v1, a1 = self.end.p, self.end.v, self.end.a
        dp = p1 - p0
        c3 = (20 * dp - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T**2) / (2 * T**3)
        c4 = (-30 * dp + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T**2) / (2 * T**4)
        c5 = (12 * dp - 6 * (v1 + v0) * T + (a1 - a0) * T**2) / (2 * T**5)
        return np.array([p0, v0, a0 / 2, c3, c4, c5])

    def sample(self, tau_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p, v, a at times τ (s, relative to t0), each of shape (len(τ), n)."""
        c = self.coefficients()
        tau = np.asarray(tau_s, dtype=float)[:, None]
        p = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
        v = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])))
        a = 2 * c[2] + tau * (6 * c[3] + tau * (12 * c[4] + tau * 20 * c[5]))
        return p, v, a

    def positions(self, tau_s: np.ndarray) -> np.ndarray:
        """Positions only at times τ (s), shape (len(τ), n)."""
        return positions_from_coefficients(self.coefficients(), tau_s)

    @staticmethod
    def hold(t0_ns: int, duration_s: float, p: np.ndarray) -> PvaSegment:
        """A command that keeps joints at rest at p."""
        rest = Pva.rest(p)
        return PvaSegment(t0_ns, duration_s, rest, rest)

    def __add__(self, other: PvaSegment) -> PvaSegment:
        return PvaSegment(self.t0_ns, self.duration_s, self.start + other.start, self.end + other.end)

    def __sub__(self, other: PvaSegment) -> PvaSegment:
        return PvaSegment(self.t0_ns, self.duration_s, self.start - other.start, self.end - other.end)


def positions_from_coefficients(c: np.ndarray, tau_s: np.ndarray) -> np.ndarray:
    """Positions at times τ from coefficients c0..c5 (see PvaSegment.coefficients), shape (len(τ), n)."""
    tau = np.asarray(tau_s, dtype=float)[:, None]
    return c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
