"""Constant-path-velocity, jerk-limited planning of a program, streamed: moves in, planned sections out.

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
- The profile is a list of constant-jerk phases, sampled by section.py.

Streaming (bounded memory, a 2 M-move program in a few hundred MB): moves come in program order (a
gcode.ProgramReader), segments are made and measured in batches, and a section goes out for every stretch whose
speeds no later move can change: the chains that have ended (a stop at rest ends a chain), and, in a long
chain, its runs up to a settled boundary (profile.settled_boundary: the braking distance bounds how far back a
later run can reach). The numbers are those of planning the whole program at once: the same operations on the
same values, running sums carried from section to section.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Iterable, Iterator

import numpy as np

from hybridpos.config import PathLimits
from hybridpos.geometry import Segment
from trajectory_node import profile
from trajectory_node.blend import blended_segments
from trajectory_node.gcode import Dwell, Move, Program, program_items
from trajectory_node.section import SMALL_SAMPLE, FeedReduction, PathSection, PathStatus, path_points
from trajectory_node.segtable import SegmentTable

__all__ = ["FeedReduction", "PathStatus", "PathStream", "PlannedPath", "plan_path", "plan_sections"]

TANGENT_TOLERANCE_RAD = 1e-4
BATCH_SEGMENTS = 4096  # segments measured at once
SETTLE_SEGMENTS = 4 * BATCH_SEGMENTS  # an open chain this long is cut at a settled run boundary if it has one

_COLUMNS = ("length", "limit", "chain_start", "accel", "jerk", "rapid", "feed", "move", "line", "laser",
            "curvature", "s0")


class _Planner:
    """The state of one streamed planning: the open stretch (segments planned once their speeds are settled)."""

    def __init__(self, limits: PathLimits, batch_segments: int, settle_segments: int) -> None:
        self.limits = limits
        self.batch_segments, self.settle_segments = batch_segments, settle_segments
        self.moves: dict[int, Move] = {}  # moves whose segments are still to come
        self.n_moves = 0
        self.dwells_of_move: dict[int, list[tuple[int, Dwell]]] = {}  # dwells before a move, until it is measured
        self.pending_dwells: list[tuple[int, Dwell]] = []  # before the next move (at the end: after the last)
        self.n_dwells = 0
        self.seg_dwells: dict[int, list[tuple[int, Dwell]]] = {}  # by global index of the segment they precede
        self.batch: list[tuple[Segment, int]] = []
        self.open: dict[str, np.ndarray] = {}
        self.open_tables: list[SegmentTable] = []
        self.n_segments = 0  # measured so far; the open stretch is the last len(open["length"]) of them
        self.s_end_m = 0.0
        self.t_end_s = 0.0
        self.start_speed: float | None = None  # the open stretch continues a chain, entering at this speed
        self.settle_at = settle_segments
        self.prev: tuple[np.ndarray, bool, int] | None = None  # end tangent, rapid, move of the last segment
        self.held: FeedReduction | None = None  # of a move that may go on in the next section

    def run(self, items: Iterable[Move | Dwell]) -> Iterator[PathSection]:
        for pair in blended_segments(self._moves(items)):
            self.batch.append(pair)
            if len(self.batch) >= self.batch_segments:
                self._measure()
                yield from self._emit(final=False)
        self._measure()
        yield from self._emit(final=True)

    def _moves(self, items: Iterable[Move | Dwell]) -> Iterator[tuple[Move, bool]]:
        for item in items:
            if isinstance(item, Dwell):
                self.pending_dwells.append((self.n_dwells, item))
                self.n_dwells += 1
                continue
            m = self.n_moves
            self.moves[m] = item
            if self.pending_dwells:
                self.dwells_of_move[m], self.pending_dwells = self.pending_dwells, []
            self.n_moves += 1
            yield item, m in self.dwells_of_move

    def _measure(self) -> None:
        """Tables, limits and chain starts of the batch; appended to the open stretch."""
        if not self.batch:
            return
        segments = [seg for seg, _ in self.batch]
        move_list = [m for _, m in self.batch]
        move_idx = np.array(move_list)
        moves = [self.moves[m] for m in move_list]
        self.batch = []
        table = SegmentTable(segments, self.s_end_m)
        lim = self.limits
        rapid = np.array([m.rapid for m in moves])
        feed = np.array([m.feed_m_s for m in moves])
        with np.errstate(divide="ignore"):
            centripetal = np.sqrt(lim.centripetal_acceleration_m_s2 / table.curvature_magnitude)
        limit = np.where(rapid, np.minimum(feed, lim.rapid_velocity_m_s),
                         np.minimum(np.minimum(feed, lim.max_feed_m_s), centripetal))
        tan_start, tan_end = table.start_tangents(), table.end_tangents()
        n = len(segments)
        before = np.ones(n, dtype=bool)  # a segment with nothing before it starts a chain
        starts_move = np.ones(n, dtype=bool)
        chain_start = np.ones(n, dtype=bool)
        ends, prev_rapid, prev_move = tan_end[:-1], rapid[:-1], move_idx[:-1]
        if self.prev is not None:
            ends = np.vstack((self.prev[0][None], ends))
            prev_rapid = np.concatenate(([self.prev[1]], prev_rapid))
            prev_move = np.concatenate(([self.prev[2]], prev_move))
        else:
            before[0] = False
        b = np.flatnonzero(before)
        angle = 2.0 * np.arcsin(np.clip(np.linalg.norm(ends - tan_start[b], axis=1) / 2.0, 0.0, 1.0))
        starts_move[b] = move_idx[b] != prev_move
        has_dwell = np.array([m in self.dwells_of_move for m in move_list]) if self.dwells_of_move else \
            np.zeros(n, dtype=bool)
        chain_start[b] = prev_rapid | rapid[b] | (angle > TANGENT_TOLERANCE_RAD) | (starts_move[b] & has_dwell[b])
        for n_local in np.flatnonzero(starts_move & has_dwell).tolist():
            self.seg_dwells[self.n_segments + n_local] = self.dwells_of_move.pop(int(move_idx[n_local]))
        for m in [m for m in self.moves if m < move_list[-1]]:
            del self.moves[m]
        columns = {
            "length": table.length, "limit": limit, "chain_start": chain_start,
            "accel": np.where(rapid, lim.rapid_acceleration_m_s2, lim.cutting_acceleration_m_s2),
            "jerk": np.where(rapid, lim.rapid_jerk_m_s3, lim.cutting_jerk_m_s3), "rapid": rapid, "feed": feed,
            "move": move_idx, "line": np.array([m.line for m in moves]), "laser": np.array([m.laser_on for m in moves]),
            "curvature": table.curvature_magnitude, "s0": table.s0,
        }
        self.open = {k: np.concatenate((self.open[k], v)) if self.open else v for k, v in columns.items()}
        self.open_tables.append(table)
        self.n_segments += n
        self.s_end_m = table.s_end_m
        self.prev = (tan_end[-1], bool(rapid[-1]), int(move_idx[-1]))

    def _emit(self, final: bool) -> Iterator[PathSection]:
        """The section of the open stretch whose speeds are settled (all of it when `final`)."""
        n = len(self.open["length"]) if self.open else 0
        if n == 0:
            return
        end_speed = None
        if final:
            cut = n
        else:
            starts = np.flatnonzero(self.open["chain_start"])
            cut = int(starts[-1]) if len(starts) else 0  # the last chain may go on
            if n - cut >= self.settle_at:
                settled = self._settle(cut)
                if settled is None:
                    self.settle_at = 2 * (n - cut)
                else:
                    cut, end_speed = settled
            if cut == 0:
                return
        yield self._section(cut, end_speed, final)
        self.open = {k: v[cut:] for k, v in self.open.items()}
        self.open_tables = [SegmentTable.join(self.open_tables, cut)] if n > cut else []
        self.start_speed = end_speed
        self.settle_at = self.settle_segments

    def _settle(self, chain_from: int) -> tuple[int, float] | None:
        """(open index, speed) of a settled run boundary in the open chain starting at `chain_from`."""
        limit = self.open["limit"][chain_from:]
        first = np.flatnonzero(np.concatenate(([True], limit[1:] != limit[:-1])))
        if len(first) < 3:
            return None
        length = np.add.reduceat(self.open["length"][chain_from:], first)[:-1].tolist()  # the last run goes on
        start = self.start_speed if chain_from == 0 and self.start_speed is not None else 0.0
        settled = profile.settled_boundary(length, limit[first[:-1]].tolist(), float(limit[first[-1]]),
                                           float(self.open["accel"][chain_from]), float(self.open["jerk"][chain_from]),
                                           start)
        return None if settled is None else (chain_from + int(first[settled[0]]), settled[1])

    def _section(self, cut: int, end_speed: float | None, final: bool) -> PathSection:
        c = {k: v[:cut] for k, v in self.open.items()}
        seg0 = self.n_segments - len(self.open["length"])
        runs = profile.plan_runs(c["limit"], c["length"], c["s0"], c["chain_start"], c["accel"], c["jerk"],
                                 start_m_s=self.start_speed, end_m_s=end_speed)
        dwells: dict[int, Dwell] = {}
        dwells_before_run: dict[int, list[tuple[int, float]]] = {}
        for g in sorted(g for g in self.seg_dwells if seg0 <= g < seg0 + cut):  # dwells start runs
            k = int(np.searchsorted(runs.first, g - seg0))
            if k < len(runs.first) and runs.first[k] == g - seg0:
                attached = self.seg_dwells.pop(g)
                dwells.update(attached)
                dwells_before_run[k] = [(idx, d.duration_s) for idx, d in attached]
        at_end = None
        if final:
            dwells.update(self.pending_dwells)
            at_end = [(idx, d.duration_s) for idx, d in self.pending_dwells]
        rows, t_end = profile.phase_rows(runs, dwells_before_run, self.t_end_s, at_end)
        self.t_end_s = t_end
        reductions = self._feed_reductions(runs, c)
        if self.held is not None:
            if reductions and reductions[0].move_index == self.held.move_index:
                if self.held.planned_m_s <= reductions[0].planned_m_s:
                    reductions[0] = self.held
            else:
                reductions.insert(0, self.held)
            self.held = None
        if not final and reductions and reductions[-1].move_index == int(c["move"][-1]):
            self.held = reductions.pop()
        table = SegmentTable.join(self.open_tables, 0, cut)
        return PathSection(table, rows, c["move"], c["line"], c["laser"], dwells, t_end if final else None,
                           tuple(reductions))

    def _feed_reductions(self, runs: profile.Runs, c: dict[str, np.ndarray]) -> list[FeedReduction]:
        limits = self.limits
        run_of_seg = np.repeat(np.arange(len(runs.first)), runs.last - runs.first + 1)
        plateau = runs.plateau_m_s[run_of_seg]
        feed = c["feed"]
        reduced = np.flatnonzero(~c["rapid"] & (plateau < feed * (1.0 - 1e-9)))
        worst: dict[int, tuple[float, str, int, float]] = {}
        for n in reduced.tolist():
            m, feed_n = int(c["move"][n]), float(feed[n])
            lim, u = float(runs.limit_m_s[run_of_seg[n]]), float(plateau[n])
            if lim < feed_n * (1.0 - 1e-9):
                if limits.max_feed_m_s < feed_n and lim == limits.max_feed_m_s:
                    reason = f"above max_feed_m_s = {limits.max_feed_m_s:g} m/s"
                else:
                    radius = 1.0 / float(c["curvature"][n])
                    reason = (f"v²/r on the r = {radius * 1e3:.4g} mm arc above centripetal_acceleration_m_s2 = "
                              f"{limits.centripetal_acceleration_m_s2:g} m/s²")
            else:
                reason = "too short to reach F with the jerk-limited ramps"
            if m not in worst or u < worst[m][0]:
                worst[m] = (u, reason, int(c["line"][n]), feed_n)
        return [FeedReduction(m, line, f, v, why) for m, (v, why, line, f) in sorted(worst.items())]


def plan_sections(items: Iterable[Move | Dwell], limits: PathLimits, *, batch_segments: int = BATCH_SEGMENTS,
                  settle_segments: int = SETTLE_SEGMENTS) -> Iterator[PathSection]:
    """The planned path of a program's moves and dwells (in program order, as a ProgramReader gives them),
    section by section in time order; the last one is `final`. Nothing for no moves."""
    return _Planner(limits, batch_segments, settle_segments).run(items)


class PlannedPath(PathSection):
    """The whole planned motion as one section, with its program and every feed reduction."""

    def __init__(self, program: Program, sections: list[PathSection]) -> None:
        offsets = np.cumsum([0] + [len(s.table.length) for s in sections[:-1]])
        rows = np.concatenate([s._rows + np.array([0, 0, 0, 0, 0, off, off, 0]) for s, off in zip(sections, offsets)])
        table = SegmentTable.join([s.table for s in sections])
        seg_move, seg_line, seg_laser = (np.concatenate([getattr(s, k) for s in sections])
                                         for k in ("seg_move", "seg_line", "seg_laser"))
        super().__init__(table, rows, seg_move, seg_line, seg_laser,
                         {i: d for s in sections for i, d in s.dwells.items()}, sections[-1].duration_s,
                         tuple(r for s in sections for r in s.feed_reductions))
        self.program = program

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The planned geometry (the program's segments, with G64 fillets where corners were blended)."""
        return self.table.segments

    def path_points(self, spacing_m: float) -> np.ndarray:
        """(n, 3) points of the whole planned path, at most spacing_m apart (for /trajectory/path)."""
        return path_points([self], spacing_m)


def plan_path(program: Program, limits: PathLimits) -> PlannedPath:
    """Plan the whole program under the TCP path limits (see the module docstring)."""
    return PlannedPath(program, list(plan_sections(program_items(program), limits)))


class PathStream:
    """Samples planned sections as time goes on, holding only those around the times asked for (trajectory_node:
    memory stays bounded on a long program). Each call may not ask for times before the section of the earliest
    time of the call before; the numbers are those of the whole path (PlannedPath)."""

    def __init__(self, sections: Iterable[PathSection]) -> None:
        self._source = iter(sections)
        self._loaded: list[PathSection] = []
        self._exhausted = False

    def _reach(self, t_s: float) -> None:
        """Load sections until one starts after t (or there are no more)."""
        while not self._exhausted and (not self._loaded or self._loaded[-1].start_s <= t_s):
            section = next(self._source, None)
            if section is None:
                self._exhausted = True
            else:
                self._loaded.append(section)
        if not self._loaded:
            raise ValueError("the planned path has no section")

    def _index(self, t_s: float) -> int:
        return max(bisect_right([s.start_s for s in self._loaded], t_s) - 1, 0)

    def sample(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As PlannedPath.sample."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        self._reach(float(t.max()))
        del self._loaded[:self._index(float(t.min()))]
        small = len(t) <= SMALL_SAMPLE
        which = np.maximum(np.searchsorted([s.start_s for s in self._loaded], t, side="right") - 1, 0)
        if which.min() == which.max():
            return self._loaded[int(which[0])].sample(t, small)
        p, v, a = np.empty((len(t), 3)), np.empty((len(t), 3)), np.empty((len(t), 3))
        for i in np.unique(which).tolist():
            sel = which == i
            p[sel], v[sel], a[sel] = self._loaded[i].sample(t[sel], small)
        return p, v, a

    def status_at(self, t_s: float) -> PathStatus:
        """As PlannedPath.status_at."""
        self._reach(t_s)
        return self._loaded[self._index(t_s)].status_at(t_s)
