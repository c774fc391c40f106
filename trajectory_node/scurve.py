"""Jerk-limited (S-curve) velocity changes along a path, in closed form.

A change of path speed from v1 to v2 that starts and ends with zero path acceleration, with |s̈| <= a and
|s⃛| <= j, in minimum time (the symmetric profile ruckig finds; a test checks it against ruckig):
    Δv = |v2 − v1|
    Δv >= a²/j:  jerk phase Tj = a/j, constant-acceleration phase Ta = Δv/a − a/j, jerk phase Tj
    Δv <  a²/j:  Tj = √(Δv/j), Ta = 0 (the acceleration peaks at √(Δv·j) < a)
    duration T = 2·Tj + Ta; the profile is point-symmetric, so its distance is D = (v1 + v2)/2 · T.

`reach_speed` inverts D for the highest speed reachable from w within a distance L:
    Δ >= a²/j:  Δ²/(2a) + Δ·(w/a + a/(2j)) + (w·a/j − L) = 0
    Δ <  a²/j:  x³ + 2w·x − L·√j = 0 with x = √Δ (one real root, Cardano, polished by Newton)
"""

from __future__ import annotations

import math

Phase = tuple[float, float]  # (duration_s, jerk_m_s3)


def ramp_times(dv_m_s: float, acceleration_m_s2: float, jerk_m_s3: float) -> tuple[float, float]:
    """(Tj, Ta) of a speed change by |dv|: jerk phases of Tj each around a constant-acceleration Ta."""
    dv = abs(dv_m_s)
    a, j = acceleration_m_s2, jerk_m_s3
    if dv >= a * a / j:
        return a / j, dv / a - a / j
    return math.sqrt(dv / j), 0.0


def ramp_duration(v1_m_s: float, v2_m_s: float, acceleration_m_s2: float, jerk_m_s3: float) -> float:
    tj, ta = ramp_times(v2_m_s - v1_m_s, acceleration_m_s2, jerk_m_s3)
    return 2.0 * tj + ta


def ramp_distance(v1_m_s: float, v2_m_s: float, acceleration_m_s2: float, jerk_m_s3: float) -> float:
    """D = (v1 + v2)/2 · T."""
    return 0.5 * (v1_m_s + v2_m_s) * ramp_duration(v1_m_s, v2_m_s, acceleration_m_s2, jerk_m_s3)


def ramp_phases(v1_m_s: float, v2_m_s: float, acceleration_m_s2: float, jerk_m_s3: float) -> list[Phase]:
    """The constant-jerk phases (duration, jerk) of the speed change; empty if v1 == v2."""
    if v1_m_s == v2_m_s:
        return []
    tj, ta = ramp_times(v2_m_s - v1_m_s, acceleration_m_s2, jerk_m_s3)
    j = math.copysign(jerk_m_s3, v2_m_s - v1_m_s)
    phases = [(tj, j)]
    if ta > 0.0:
        phases.append((ta, 0.0))
    phases.append((tj, -j))
    return phases


def reach_speed(w_m_s: float, length_m: float, acceleration_m_s2: float, jerk_m_s3: float) -> float:
    """The highest u >= w with ramp_distance(w, u) <= L."""
    w, L, a, j = w_m_s, max(length_m, 0.0), acceleration_m_s2, jerk_m_s3
    dv_knee = a * a / j
    if (2.0 * w + dv_knee) * a / j <= L:  # the ramp has a constant-acceleration phase
        qa, qb, qc = 1.0 / (2.0 * a), w / a + a / (2.0 * j), w * a / j - L
        return w + 2.0 * (-qc) / (qb + math.sqrt(qb * qb - 4.0 * qa * qc))  # stable root of the quadratic
    p, q = 2.0 * w, -L * math.sqrt(j)
    root = math.sqrt(q * q / 4.0 + p**3 / 27.0)
    x = math.cbrt(-q / 2.0 + root) + math.cbrt(-q / 2.0 - root)
    for _ in range(3):  # Newton polish against the cancellation in Cardano's formula when p >> |q|
        f, df = x**3 + p * x + q, 3.0 * x * x + p
        if df <= 0.0:
            break
        x -= f / df
    return w + max(x, 0.0) ** 2


def peak_speed(w1_m_s: float, w2_m_s: float, length_m: float, limit_m_s: float,
               acceleration_m_s2: float, jerk_m_s3: float) -> float:
    """The highest plateau u <= limit with D(w1, u) + D(u, w2) <= L, given D(min(w), max(w)) <= L.

    Ramps only where the plateau is above the boundary speed; equal boundary speeds have the closed
    form reach_speed(w, L/2); otherwise bisection on the monotone total distance.
    """
    a, j = acceleration_m_s2, jerk_m_s3

    def total(u: float) -> float:
        return ((ramp_distance(w1_m_s, u, a, j) if u > w1_m_s else 0.0)
                + (ramp_distance(u, w2_m_s, a, j) if u > w2_m_s else 0.0))

    if total(limit_m_s) <= length_m:
        return limit_m_s
    if w1_m_s == w2_m_s:
        return min(limit_m_s, reach_speed(w1_m_s, 0.5 * length_m, a, j))
    lo, hi = max(w1_m_s, w2_m_s), limit_m_s
    lo = min(lo, hi)
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if total(mid) <= length_m:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return lo
