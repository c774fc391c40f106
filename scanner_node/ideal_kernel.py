"""One period of the ideal scanner as one compiled call (numba), the float operations of the numpy code it replaces.

For the command's quintic Hermite (coefficients as hybridpos.pva.PvaSegment.coefficients, with T, T², … T⁵ the
Python floats that method computes) the kernel evaluates, per axis and in the same order of operations:
the commanded deflection at every scanner step τ_i (positions_from_coefficients' Horner form), the steps at
which some axis is beyond the field (|u| > limit), the largest |u| per axis, the entries into saturation
(continuing the previous period's last step), the commanded deflection at t_k clamped to the field, and the
clamped deflection at the fine times (t + T). No FMA contraction (numba's default, fastmath off), so the
numbers equal numpy's bit for bit (tests/unit/test_scanner.py).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def ideal_period(ends: np.ndarray, powers: np.ndarray, tau_s: np.ndarray, fine_s: np.ndarray, period_s: float,
                 limit_m: np.ndarray, was_saturated: bool, deflection_out: np.ndarray, state_out: np.ndarray,
                 peak_out: np.ndarray) -> tuple[int, int, bool]:
    """`ends` (6, 3): p0, v0, a0, p1, v1, a1; `powers` (5,): T … T⁵; `tau_s` the scanner steps in (0, T];
    `fine_s` (n,) the fine times relative to t_k. Fills deflection_out (n, 3) (clamped, at fine_s + period_s),
    state_out (3,) (clamped deflection at the last step) and peak_out (3,); returns (saturated steps, onsets,
    saturated at the last step)."""
    T, T2, T3, T4, T5 = powers[0], powers[1], powers[2], powers[3], powers[4]
    m = tau_s.shape[0]
    c = np.empty((6, 3))
    for j in range(3):
        p0, v0, a0, p1, v1, a1 = ends[0, j], ends[1, j], ends[2, j], ends[3, j], ends[4, j], ends[5, j]
        dp = p1 - p0
        c[0, j], c[1, j], c[2, j] = p0, v0, a0 / 2
        c[3, j] = (20 * dp - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T2) / (2 * T3)
        c[4, j] = (-30 * dp + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T2) / (2 * T4)
        c[5, j] = (12 * dp - 6 * (v1 + v0) * T + (a1 - a0) * T2) / (2 * T5)
    saturated_steps, onsets, flag = 0, 0, was_saturated
    for j in range(3):
        peak_out[j] = 0.0
    for i in range(m):
        t = tau_s[i]
        beyond = False
        for j in range(3):
            u = c[0, j] + t * (c[1, j] + t * (c[2, j] + t * (c[3, j] + t * (c[4, j] + t * c[5, j]))))
            a = abs(u)
            if a > limit_m[j]:
                beyond = True
            if a > peak_out[j]:
                peak_out[j] = a
            if i == m - 1:
                state_out[j] = min(max(u, -limit_m[j]), limit_m[j])
        if beyond:
            saturated_steps += 1
            if not flag:
                onsets += 1
        flag = beyond
    for k in range(fine_s.shape[0]):
        t = fine_s[k] + period_s
        for j in range(3):
            u = c[0, j] + t * (c[1, j] + t * (c[2, j] + t * (c[3, j] + t * (c[4, j] + t * c[5, j]))))
            deflection_out[k, j] = min(max(u, -limit_m[j]), limit_m[j])
    return saturated_steps, onsets, flag


@numba.njit(cache=True, nogil=True)
def ideal_run(ends: np.ndarray, powers: np.ndarray, tau_s: np.ndarray, fine_s: np.ndarray, period_s: float,
              limit_m: np.ndarray, was_saturated: bool, tcp_true_m: np.ndarray, tcp_actual_out: np.ndarray,
              state_out: np.ndarray, peak_out: np.ndarray, steps_out: np.ndarray, onsets_out: np.ndarray,
              ) -> tuple[int, bool]:
    """`ideal_period` over K consecutive cycles (the batch engine's scanner): `ends` (K, 6, 3), `fine_s` and
    `tcp_true_m` (K, n) and (K, n, 3); fills tcp_actual_out (K, n, 3) (tcp_true + deflection), state_out and
    peak_out (K, 3), steps_out and onsets_out (K,). Stops at the first command that is not finite; returns its
    index (K when all are) and whether the last step done was saturated."""
    flag = was_saturated
    deflection = np.empty((fine_s.shape[1], 3))
    for k in range(ends.shape[0]):
        for r in range(6):
            for j in range(3):
                if not math.isfinite(ends[k, r, j]):
                    return k, flag
        steps, onsets, flag = ideal_period(ends[k], powers, tau_s, fine_s[k], period_s, limit_m, flag, deflection,
                                           state_out[k], peak_out[k])
        steps_out[k], onsets_out[k] = steps, onsets
        for q in range(fine_s.shape[1]):
            for j in range(3):
                tcp_actual_out[k, q, j] = tcp_true_m[k, q, j] + deflection[q, j]
    return ends.shape[0], flag
