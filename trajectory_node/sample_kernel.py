"""Path sampling at given times as one compiled loop (numba), in plain double arithmetic: per time, the
operations of a scalar Python evaluation of trajectory_node.section's formulas (bisection on the phase start
times and on the segment starts of the phase's run, the cubic s(τ), then p, T, K of trajectory_node.segtable
with libm's cos and sin), the same numbers as that evaluation (tests/unit/test_planner_stream.py). The
numpy path of PathSection.sample (np.cos, vectorised) may differ from it in the last bits; this one is what
trajectory_node publishes and the batch engine records.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _bisect_right(a: np.ndarray, x: float, lo: int, hi: int) -> int:
    """Python's bisect.bisect_right(a, x, lo, hi)."""
    while lo < hi:
        mid = (lo + hi) // 2
        if x < a[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


@numba.njit(cache=True, nogil=True)
def sample_times(times_s: np.ndarray, rows: np.ndarray, s0: np.ndarray, length: np.ndarray,
                 packed: np.ndarray) -> np.ndarray:
    """(3, n, 3): p, v, a at each time. `rows` the section's phase rows (t0, s0, v0, a0, jerk, first and last
    segment, dwell), `s0`, `length` and `packed` (c, e1, e2, d, r, φ0, ω per segment) its segment table's."""
    out = np.empty((3, times_s.shape[0], 3))
    for q in range(times_s.shape[0]):
        t = times_s[q]
        i = max(_bisect_right(rows[:, 0], t, 0, rows.shape[0]) - 1, 0)
        t0, s_0, v0, a0, jk = rows[i, 0], rows[i, 1], rows[i, 2], rows[i, 3], rows[i, 4]
        lo, hi = int(rows[i, 5]), int(rows[i, 6])
        tau = t - t0 if t > t0 else 0.0
        s = s_0 + tau * (v0 + tau * (a0 / 2 + tau * jk / 6))
        sd = v0 + tau * (a0 + tau * jk / 2)
        sdd = a0 + tau * jk
        seg = min(max(_bisect_right(s0, s, lo, hi + 1) - 1, lo), hi)
        u = s - s0[seg]
        if u < 0.0:  # min(max(u, 0.0), length) as Python evaluates it (the first of equal values)
            u = 0.0
        if length[seg] < u:
            u = length[seg]
        g = packed[seg]
        r, w = g[12], g[14]
        phi = g[13] + w * u
        co, si = math.cos(phi), math.sin(phi)
        rw, rww = r * w, -r * w * w
        sd2 = sd * sd
        for j in range(3):
            rj = co * g[3 + j] + si * g[6 + j]
            tj = rw * (co * g[6 + j] - si * g[3 + j]) + g[9 + j]
            out[0, q, j] = g[j] + r * rj + u * g[9 + j]
            out[1, q, j] = tj * sd
            out[2, q, j] = tj * sdd + rww * rj * sd2
    return out
