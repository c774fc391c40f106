"""Constant-path-velocity, jerk-limited planning of a parsed program, and cheap sampling of the result.

The path is the program's segments laid end to end on one arc-length coordinate s (DESIGN §5):
- Junctions whose directions differ by <= TANGENT_TOLERANCE_RAD are tangent and passed at speed; the step in
  path acceleration there (κ jumps) is intended. Every other junction, and every junction next to a G0 or a
  G4, stops at rest, unless G64 P replaced a line–line corner by a tangent fillet arc whose deviation from the
  corner is <= P (see blend.py). G61 and G61.1 behave alike: tangent junctions pass in every mode.
- Between stops (a chain), each segment has a speed limit u = min(F, max feed, √(a_n,max/κ)); rapids use
  the rapid velocity and the rapid acceleration and jerk. Runs of equal limit, their boundary speeds and
  plateaus, and the jerk-limited ramps inside the faster run at each speed change come from profile.py
  (closed forms in scurve.py), so no segment is ever driven above its limit. A cutting plateau below F is a
  feed reduction and is reported with its line, value and reason.
- The profile is a list of constant-jerk phases: s(τ) = s0 + v0·τ + a0·τ²/2 + j·τ³/6 from the phase start.
  Sampling at time t: phase by bisection on start times, s, ṡ, s̈ from the cubic, segment by bisection on
  segment starts, then p = p(s), v = T·ṡ, a = T·s̈ + K·ṡ² (T tangent, K = dT/ds curvature vector).
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

from hybridpos.config import PathLimits
from hybridpos.geometry import Segment
from trajectory_node import profile
from trajectory_node.blend import planned_segments
from trajectory_node.gcode import Program
from trajectory_node.segtable import SegmentTable

TANGENT_TOLERANCE_RAD = 1e-4
_SMALL_SAMPLE = 8  # up to this many times per call, sample with plain floats (cheaper than numpy)


@dataclass(frozen=True)
class PathStatus:
    move_index: int
    line: int
    laser_on: bool
    done: bool


@dataclass(frozen=True)
class FeedReduction:
    """A move that runs (in part) at a plateau below its programmed F."""

    move_index: int
    line: int
    feed_m_s: float  # programmed
    planned_m_s: float  # the plateau actually planned
    reason: str

    def describe(self) -> str:
        return (f"line {self.line}: F {self.feed_m_s * 60:.4g} m/min reduced to {self.planned_m_s * 60:.4g} m/min "
                f"({self.reason})")


class PlannedPath:
    """The planned motion: geometry table, constant-jerk phases and the status bookkeeping."""

    def __init__(self, program: Program, table: SegmentTable, seg_move: list[int], phases: np.ndarray,
                 duration_s: float, feed_reductions: tuple[FeedReduction, ...]) -> None:
        self.program = program
        self.table = table
        self.seg_move = seg_move
        self.duration_s = duration_s
        self.feed_reductions = feed_reductions
        rows = phases  # (t0, s0, v0, a0, jerk, seg_lo, seg_hi, dwell_index), see profile.py
        self._rows = rows
        self._t0_list = rows[:, 0].tolist()
        self._t0, self._s0, self._v0, self._a0, self._j = rows[:, :5].T.copy()
        self._lo, self._hi, self._dwell = rows[:, 5:].T.astype(int)

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The planned geometry (the program's segments, with G64 fillets where corners were blended)."""
        return self.table.segments

    def sample(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations (each (len(t), 3)) at times t; at rest outside [0, duration]."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        if len(t) <= _SMALL_SAMPLE:
            return self._sample_small(t.tolist())
        i = np.maximum(np.searchsorted(self._t0, t, side="right") - 1, 0)
        tau = np.maximum(t - self._t0[i], 0.0)
        v0, a0, jk = self._v0[i], self._a0[i], self._j[i]
        s = self._s0[i] + tau * (v0 + tau * (a0 / 2 + tau * jk / 6))
        sd = v0 + tau * (a0 + tau * jk / 2)
        sdd = a0 + tau * jk
        seg = np.clip(np.searchsorted(self.table.s0, s, side="right") - 1, self._lo[i], self._hi[i])
        u = np.clip(s - self.table.s0[seg], 0.0, self.table.length[seg])
        p, tan, k = self.table.evaluate(seg, u)
        return p, tan * sd[:, None], tan * sdd[:, None] + k * (sd * sd)[:, None]

    def _sample_small(self, times: list[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ps, vs, as_ = [], [], []
        s0_list, length_list = self.table.s0_list, self.table.length_list
        for t in times:
            i = max(bisect_right(self._t0_list, t) - 1, 0)
            t0, s0, v0, a0, jk, lo_f, hi_f, _ = self._rows[i].tolist()
            lo, hi = int(lo_f), int(hi_f)
            tau = t - t0 if t > t0 else 0.0
            s = s0 + tau * (v0 + tau * (a0 / 2 + tau * jk / 6))
            sd = v0 + tau * (a0 + tau * jk / 2)
            sdd = a0 + tau * jk
            seg = min(max(bisect_right(s0_list, s, lo, hi + 1) - 1, lo), hi)
            u = min(max(s - s0_list[seg], 0.0), length_list[seg])
            p, tan, k = self.table.evaluate_one(seg, u)
            sd2 = sd * sd
            ps.append(p)
            vs.append([tan[0] * sd, tan[1] * sd, tan[2] * sd])
            as_.append([tan[0] * sdd + k[0] * sd2, tan[1] * sdd + k[1] * sd2, tan[2] * sdd + k[2] * sd2])
        p, v, a = np.array((ps, vs, as_))  # one allocation for the three (n, 3) results
        return p, v, a

    def status_at(self, t_s: float) -> PathStatus:
        """Program line, move index and laser state at time t; done from duration_s on."""
        moves = self.program.moves
        if t_s >= self.duration_s:
            last = moves[-1]
            return PathStatus(len(moves) - 1, last.line, False, True)
        i = max(bisect_right(self._t0_list, t_s) - 1, 0)
        t0, s0, v0, a0, jk, lo_f, hi_f, dwell = self._rows[i].tolist()
        lo, hi = int(lo_f), int(hi_f)
        if dwell >= 0:
            d = self.program.dwells[int(dwell)]
            return PathStatus(min(d.before_move, len(moves) - 1), d.line, d.laser_on, False)
        tau = max(t_s - t0, 0.0)
        s = s0 + tau * (v0 + tau * (a0 / 2 + tau * jk / 6))
        seg = min(max(bisect_right(self.table.s0_list, s, lo, hi + 1) - 1, lo), hi)
        m = self.seg_move[seg]
        return PathStatus(m, moves[m].line, moves[m].laser_on, False)

    def path_points(self, spacing_m: float) -> np.ndarray:
        """(n, 3) points of the whole planned path, at most spacing_m apart (for /trajectory/path)."""
        return self.table.points(spacing_m)


# --- planning -------------------------------------------------------------------------------------


def plan_path(program: Program, limits: PathLimits) -> PlannedPath:
    """Plan the program under the TCP path limits (see the module docstring)."""
    segments, seg_move = planned_segments(program)
    table = SegmentTable(segments)
    moves = program.moves
    move_arr = np.array(seg_move)
    rapid = np.array([m.rapid for m in moves])[move_arr]
    feed = np.array([m.feed_m_s for m in moves])[move_arr]
    with np.errstate(divide="ignore"):
        centripetal = np.sqrt(limits.centripetal_acceleration_m_s2 / table.curvature_magnitude)
    limit = np.where(rapid, np.minimum(feed, limits.rapid_velocity_m_s),
                     np.minimum(np.minimum(feed, limits.max_feed_m_s), centripetal))
    tan_end, tan_start = table.end_tangents(), table.start_tangents()
    angle = 2.0 * np.arcsin(np.clip(np.linalg.norm(tan_end[:-1] - tan_start[1:], axis=1) / 2.0, 0.0, 1.0))
    dwell_at = np.zeros(len(moves) + 1, dtype=bool)
    for d in program.dwells:
        dwell_at[d.before_move] = True
    starts_move = np.ones(len(segments), dtype=bool)
    starts_move[1:] = move_arr[1:] != move_arr[:-1]
    chain_start = np.ones(len(segments), dtype=bool)
    dwell_before = starts_move[1:] & dwell_at[move_arr[1:]]
    chain_start[1:] = rapid[:-1] | rapid[1:] | (angle > TANGENT_TOLERANCE_RAD) | dwell_before
    accel = np.where(rapid, limits.rapid_acceleration_m_s2, limits.cutting_acceleration_m_s2)
    jerk = np.where(rapid, limits.rapid_jerk_m_s3, limits.cutting_jerk_m_s3)
    runs = profile.plan_runs(limit, table.length, table.s0, chain_start, accel, jerk)

    dwell_before_run: list[list[tuple[int, float]]] = [[] for _ in runs.first]
    dwell_at_end: list[tuple[int, float]] = []
    if program.dwells:
        run_of_chain_start = {int(first): k for k, first in enumerate(runs.first) if chain_start[first]}
        first_seg_of_move = {m: n for n, m in reversed(list(enumerate(seg_move)))}
        for idx, d in enumerate(program.dwells):
            if d.before_move >= len(moves):
                dwell_at_end.append((idx, d.duration_s))
            else:
                dwell_before_run[run_of_chain_start[first_seg_of_move[d.before_move]]].append((idx, d.duration_s))
    rows, duration = profile.phase_rows(runs, dwell_before_run, dwell_at_end)
    reductions = _feed_reductions(program, runs, seg_move, feed, rapid, limits, table)
    return PlannedPath(program, table, seg_move, rows, duration, reductions)


def _feed_reductions(program: Program, runs: profile.Runs, seg_move: list[int], feed: np.ndarray,
                     rapid: np.ndarray, limits: PathLimits, table: SegmentTable) -> tuple[FeedReduction, ...]:
    run_of_seg = np.repeat(np.arange(len(runs.first)), runs.last - runs.first + 1)
    plateau = runs.plateau_m_s[run_of_seg]
    reduced = np.flatnonzero(~rapid & (plateau < feed * (1.0 - 1e-9)))
    worst: dict[int, tuple[float, str]] = {}
    for n in reduced.tolist():
        move = program.moves[seg_move[n]]
        lim, u = float(runs.limit_m_s[run_of_seg[n]]), float(plateau[n])
        if lim < move.feed_m_s * (1.0 - 1e-9):
            if limits.max_feed_m_s < move.feed_m_s and lim == limits.max_feed_m_s:
                reason = f"above max_feed_m_s = {limits.max_feed_m_s:g} m/s"
            else:
                radius = 1.0 / float(table.curvature_magnitude[n])
                reason = (f"v²/r on the r = {radius * 1e3:.4g} mm arc above centripetal_acceleration_m_s2 = "
                          f"{limits.centripetal_acceleration_m_s2:g} m/s²")
        else:
            reason = "too short to reach F with the jerk-limited ramps"
        m = seg_move[n]
        if m not in worst or u < worst[m][0]:
            worst[m] = (u, reason)
    return tuple(FeedReduction(m, program.moves[m].line, program.moves[m].feed_m_s, v, why)
                 for m, (v, why) in sorted(worst.items()))
