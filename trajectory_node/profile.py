"""Speed profile along s: runs of equal speed limit, their plateaus, and the constant-jerk phases.

Between two stops (a chain) consecutive segments with equal limit form a run. Boundary speeds between runs
come from a forward and a backward pass, b[k+1] <= reach(b[k], L_k) and b[k] <= reach(b[k+1], L_k)
(scurve.reach_speed), so every ramp fits its run; each run's plateau u is the highest with
D(b[k], u) + D(u, b[k+1]) <= L_k (scurve.peak_speed). A chain of one run (the common case: a cut at one F,
or a corner-to-corner line) has b = 0 at both ends and u = min(limit, reach(0, L/2)) in closed form.

Each run becomes seven constant-jerk phases (zero-length ones dropped): up-ramp (+j, 0, −j), cruise at u,
down-ramp (−j, 0, +j), evaluated for all runs at once. A phase row is
(t0, s0, ṡ0, s̈0, jerk, first segment, last segment, dwell index or −1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajectory_node import scurve

_SLOT_JERK = np.array([1.0, 0.0, -1.0, 0.0, -1.0, 0.0, 1.0])


@dataclass
class Runs:
    """One entry per run, in path order."""

    first: np.ndarray  # first planned segment
    last: np.ndarray
    length_m: np.ndarray
    limit_m_s: np.ndarray
    s0_m: np.ndarray
    accel_m_s2: np.ndarray
    jerk_m_s3: np.ndarray
    b_in_m_s: np.ndarray
    b_out_m_s: np.ndarray
    plateau_m_s: np.ndarray


def plan_runs(limit_m_s: np.ndarray, length_m: np.ndarray, s0_m: np.ndarray, chain_start: np.ndarray,
              accel_m_s2: np.ndarray, jerk_m_s3: np.ndarray, *, start_m_s: float | None = None,
              end_m_s: float | None = None) -> Runs:
    """Runs and their speeds; `chain_start`, `accel`, `jerk` are per segment (the chain's limits). A stretch of
    a longer path: `start_m_s`, the first chain continues one planned before and enters at that speed;
    `end_m_s`, the last chain goes on after the stretch and leaves it at that (settled, see settled_boundary)
    speed. Such chains take the passes, as the whole chain does."""
    n = len(limit_m_s)
    new_run = chain_start.copy()
    new_run[0] = True
    new_run[1:] |= limit_m_s[1:] != limit_m_s[:-1]
    first = np.flatnonzero(new_run)
    last = np.append(first[1:] - 1, n - 1)
    length = np.add.reduceat(length_m, first)
    limit, accel, jerk = limit_m_s[first], accel_m_s2[first], jerk_m_s3[first]
    b_in, b_out = np.zeros(len(first)), np.zeros(len(first))
    plateau = np.minimum(limit, _reach_from_rest(0.5 * length, accel, jerk))
    run_starts_chain = chain_start[first].copy()
    run_starts_chain[0] = True
    chain_of_run = np.cumsum(run_starts_chain) - 1
    runs_per_chain = np.bincount(chain_of_run)
    chain_first_run = np.flatnonzero(run_starts_chain)
    passes = runs_per_chain > 1  # chains with several speed limits
    passes[0] |= start_m_s is not None
    passes[-1] |= end_m_s is not None
    for c in np.flatnonzero(passes):
        k0 = int(chain_first_run[c])
        sl = slice(k0, k0 + int(runs_per_chain[c]))
        enter = start_m_s if c == 0 and start_m_s is not None else 0.0
        leave = end_m_s if c == len(passes) - 1 and end_m_s is not None else 0.0
        b, u = _chain_speeds(length[sl].tolist(), limit[sl].tolist(), float(accel[k0]), float(jerk[k0]), enter, leave)
        b_in[sl], b_out[sl], plateau[sl] = b[:-1], b[1:], u
    return Runs(first, last, length, limit, s0_m[first], accel, jerk, b_in, b_out, plateau)


def settled_boundary(length_m: list[float], limit_m_s: list[float], next_limit_m_s: float, a: float, j: float,
                     start_m_s: float) -> tuple[int, float] | None:
    """(k, speed) of the last boundary k >= 1 between runs k−1 and k of an open chain whose speed nothing after
    it can change, or None. The runs are the chain's complete ones (entered at `start_m_s`), followed by one of
    limit `next_limit_m_s` whose end is not known yet.

    Boundary speeds are b = min(forward pass, reach(b after, L)); the forward pass is known. The true speed at
    boundary m (after the last complete run) is >= 0, so the backward pass from 0 there gives lower bounds;
    reach_speed grows with its first argument, so where that bound equals the forward speed the true speed is
    that too, and every boundary before follows exactly (the same operations as over the whole chain)."""
    m = len(length_m)
    forward = [start_m_s]
    for k in range(1, m + 1):
        nxt = next_limit_m_s if k == m else limit_m_s[k]
        forward.append(min(min(limit_m_s[k - 1], nxt), scurve.reach_speed(forward[k - 1], length_m[k - 1], a, j)))
    low = 0.0
    for k in range(m - 1, 0, -1):
        low = min(forward[k], scurve.reach_speed(low, length_m[k], a, j))
        if low == forward[k]:
            return k, forward[k]
    return None


def _reach_from_rest(length_m: np.ndarray, a: np.ndarray, j: np.ndarray) -> np.ndarray:
    """scurve.reach_speed(0, L) for arrays: Δ²/(2a) + Δ·a/(2j) = L beyond the knee, else Δ = (L·√j)^(2/3)."""
    qb = a / (2.0 * j)
    quadratic = 2.0 * length_m / (qb + np.sqrt(qb * qb + 2.0 * length_m / a))
    cubic = np.cbrt(length_m * np.sqrt(j)) ** 2
    return np.asarray(np.where(length_m >= a**3 / j**2, quadratic, cubic), dtype=float)


def _chain_speeds(length: list[float], limit: list[float], a: float, j: float, start: float = 0.0,
                  end: float = 0.0) -> tuple[list[float], list[float]]:
    n = len(length)
    b = [start] + [min(limit[k - 1], limit[k]) for k in range(1, n)] + [end]
    for k in range(n):
        b[k + 1] = min(b[k + 1], scurve.reach_speed(b[k], length[k], a, j))
    for k in range(n - 1, -1, -1):
        b[k] = min(b[k], scurve.reach_speed(b[k + 1], length[k], a, j))
    return b, [scurve.peak_speed(b[k], b[k + 1], length[k], limit[k], a, j) for k in range(n)]


def _ramp_times(dv: np.ndarray, a: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """scurve.ramp_times for arrays."""
    full = dv >= a * a / j
    return np.where(full, a / j, np.sqrt(dv / j)), np.where(full, dv / a - a / j, 0.0)


def phase_rows(runs: Runs, dwells_before_run: dict[int, list[tuple[int, float]]], start_s: float = 0.0,
               dwell_at_end: list[tuple[int, float]] | None = None) -> tuple[np.ndarray, float]:
    """The runs' phase rows in time order from `start_s`, and the time they end. Dwells are (dwell index,
    duration) rests, before the runs they are keyed by (in run order). With `dwell_at_end` (the path's last
    runs) also the dwells at the end and the row at rest ever after; the time returned is then the path's
    duration."""
    b_in, b_out, u, a, j = runs.b_in_m_s, runs.b_out_m_s, runs.plateau_m_s, runs.accel_m_s2, runs.jerk_m_s3
    tj_up, ta_up = _ramp_times(u - b_in, a, j)
    tj_dn, ta_dn = _ramp_times(u - b_out, a, j)
    d_up = 0.5 * (b_in + u) * (2 * tj_up + ta_up)
    d_dn = 0.5 * (u + b_out) * (2 * tj_dn + ta_dn)
    cruise = np.maximum(runs.length_m - d_up - d_dn, 0.0) / u
    dur = np.stack((tj_up, ta_up, tj_up, cruise, tj_dn, ta_dn, tj_dn), axis=1)
    jerk = _SLOT_JERK[None, :] * j[:, None]
    s, v, acc = np.empty_like(dur), np.empty_like(dur), np.empty_like(dur)
    s_k, v_k, a_k = runs.s0_m.copy(), b_in.copy(), np.zeros_like(u)
    for slot in range(7):
        s[:, slot], v[:, slot], acc[:, slot] = s_k, v_k, a_k
        d, jk = dur[:, slot], jerk[:, slot]
        s_k = s_k + d * (v_k + d * (a_k / 2 + d * jk / 6))
        v_k, a_k = v_k + d * (a_k + d * jk / 2), a_k + d * jk
        if slot == 2:  # the up-ramp ends at u with zero acceleration (snap the rounding)
            v_k, a_k = u.copy(), np.zeros_like(u)
        elif slot == 3:  # the down-ramp starts D_down before the run's end
            s_k = runs.s0_m + runs.length_m - d_dn
    pre = np.zeros(len(u))
    for k, dwells in dwells_before_run.items():
        pre[k] = sum(d for _, d in dwells)
    run_total = pre + dur.sum(axis=1)
    end_of_run = np.cumsum(np.concatenate(([start_s], run_total)))[1:]  # running sum: the same in stretches
    motion_t0 = end_of_run - run_total + pre
    t0 = motion_t0[:, None] + np.cumsum(dur, axis=1) - dur
    keep = dur > 0.0
    nr = len(u)
    key = np.arange(nr)[:, None] * 8 + np.arange(1, 8)[None, :]
    lo = np.broadcast_to(runs.first[:, None], dur.shape)
    hi = np.broadcast_to(runs.last[:, None], dur.shape)
    cols = [t0[keep], s[keep], v[keep], acc[keep], jerk[keep], lo[keep], hi[keep], np.full(int(keep.sum()), -1.0)]
    rows = np.column_stack(cols)
    keys = key[keep]
    extra, extra_keys = [], []
    for k, dwells in dwells_before_run.items():
        t = motion_t0[k] - pre[k]
        for idx, dwell_s in dwells:
            extra.append((t, runs.s0_m[k], 0.0, 0.0, 0.0, runs.first[k], runs.first[k], idx))
            extra_keys.append(k * 8)
            t += dwell_s
    end_t = float(end_of_run[-1])
    if dwell_at_end is not None:
        end_s = float(runs.s0_m[-1] + runs.length_m[-1])
        last = runs.last[-1]
        for idx, dwell_s in dwell_at_end:
            extra.append((end_t, end_s, 0.0, 0.0, 0.0, last, last, idx))
            extra_keys.append(nr * 8)
            end_t += dwell_s
        extra.append((end_t, end_s, 0.0, 0.0, 0.0, last, last, -1))  # at rest ever after
        extra_keys.append(nr * 8 + 1)
    rows = np.concatenate((rows, np.array(extra, dtype=float).reshape(-1, 8)))
    order = np.argsort(np.concatenate((keys, extra_keys)), kind="stable")
    return rows[order], end_t
