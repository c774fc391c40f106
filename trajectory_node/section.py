"""A stretch of the planned path, and cheap sampling of it (ROS-free).

A section holds whole runs of the speed profile (profile.py): their segment table (s continues from the
section before), their constant-jerk phase rows (t continues too) and, per segment, the move, program line
and laser state it belongs to. The planner hands out sections one after the other (bounded memory); the whole
path is one section (planner.PlannedPath). Sampling at time t: phase by bisection on start times, s, ṡ, s̈
from the cubic s(τ) = s0 + v0·τ + a0·τ²/2 + j·τ³/6, segment by bisection on segment starts within the
phase's run, then p = p(s), v = T·ṡ, a = T·s̈ + K·ṡ² (T tangent, K = dT/ds curvature vector).
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from trajectory_node.gcode import Dwell
from trajectory_node.sample_kernel import sample_times
from trajectory_node.segtable import SegmentTable

SMALL_SAMPLE = 8  # up to this many times per call, sample in compiled plain doubles (cheaper than numpy)
MAX_PATH_POINTS = 100_000  # /trajectory/path of a longer path keeps every 2^n-th point (for viewing)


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


class PathSection:
    """Runs of the planned path: segment table, phase rows (t0, s0, v0, a0, jerk, first and last segment of
    the run in this table, dwell index or −1) and the status bookkeeping. `final`: the path's last section,
    whose last row is the rest after `duration_s`. `feed_reductions`: of the moves that end in this section."""

    def __init__(self, table: SegmentTable, rows: np.ndarray, seg_move: np.ndarray, seg_line: np.ndarray,
                 seg_laser: np.ndarray, dwells: dict[int, Dwell], duration_s: float | None,
                 feed_reductions: tuple[FeedReduction, ...] = ()) -> None:
        self.table = table
        self.feed_reductions = feed_reductions
        self.seg_move, self.seg_line, self.seg_laser = seg_move, seg_line, seg_laser
        self.dwells = dwells
        self.final = duration_s is not None
        self.duration_s = duration_s if duration_s is not None else float("inf")
        self._rows = rows
        self._t0_list = rows[:, 0].tolist()
        self.start_s = self._t0_list[0]
        self._t0, self._s0, self._v0, self._a0, self._j = rows[:, :5].T.copy()
        self._lo, self._hi, self._dwell = rows[:, 5:].T.astype(int)

    def sample(self, t_s: np.ndarray, small: bool | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations (each (len(t), 3)) at times t; at rest after the end.
        `small`: sample in compiled plain doubles (default: for up to SMALL_SAMPLE times)."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        if small if small is not None else len(t) <= SMALL_SAMPLE:
            return self._sample_small(t)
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

    def _sample_small(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sampling in compiled plain doubles (trajectory_node.sample_kernel): what the setpoints use."""
        p, v, a = sample_times(t_s, self._rows, self.table.s0, self.table.length, self.table.packed)
        return p, v, a

    def status_at(self, t_s: float) -> PathStatus:
        """Program line, move index and laser state at time t; done from duration_s on."""
        if t_s >= self.duration_s:
            return PathStatus(int(self.seg_move[-1]), int(self.seg_line[-1]), False, True)
        i = max(bisect_right(self._t0_list, t_s) - 1, 0)
        t0, s0, v0, a0, jk, lo_f, hi_f, dwell = self._rows[i].tolist()
        lo, hi = int(lo_f), int(hi_f)
        if dwell >= 0:
            d = self.dwells[int(dwell)]
            return PathStatus(min(d.before_move, int(self.seg_move[-1])), d.line, d.laser_on, False)
        tau = max(t_s - t0, 0.0)
        s = s0 + tau * (v0 + tau * (a0 / 2 + tau * jk / 6))
        seg = min(max(bisect_right(self.table.s0_list, s, lo, hi + 1) - 1, lo), hi)
        return PathStatus(int(self.seg_move[seg]), int(self.seg_line[seg]), bool(self.seg_laser[seg]), False)


def path_points(sections: Iterable[PathSection], spacing_m: float, max_points: int = MAX_PATH_POINTS) -> np.ndarray:
    """(n, 3) points of the whole path, at most spacing_m apart (for /trajectory/path); a path of more than
    `max_points` keeps every 2^m-th of them (the smallest m that fits) and always its end point. None for no
    section."""
    kept: list[np.ndarray] = []
    count, n_kept, stride, last = 0, 0, 1, None
    for section in sections:
        p = section.table.points(spacing_m, with_end=False)
        mine = p[(count + np.arange(len(p))) % stride == 0] if stride > 1 else p
        kept.append(mine)
        count, n_kept, last = count + len(p), n_kept + len(mine), section
        while n_kept > max_points:  # the kept points have indices 0, stride, 2·stride, ...: keep every other
            kept = [np.concatenate(kept)[::2]]
            stride, n_kept = 2 * stride, len(kept[0])
    if last is None:
        return np.zeros((0, 3))
    end = last.table.evaluate(np.array([len(last.table.length) - 1]), last.table.length[-1:])[0]
    return np.concatenate((*kept, end))
