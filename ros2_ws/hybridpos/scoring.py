"""Scoring a run against the exact programmed geometry (DESIGN §9). ROS-free, SI units.

Symbols: q_i = fine TCP sample at absolute time t_i (every physics step, not only the ticks t_k);
Γ = the cutting geometry (the program's laser-on lines and arcs, kerf-compensated as planned); w(t) = the
setpoint at time t, the two-point PVA command of cycle k evaluated by its quintic Hermite for t ∈ (t_k, t_k+1]
(DESIGN §3).

- Cutting window [t_a, t_b]: t_a = first stamp with |w(t_k) − start of the first cutting move| <= 1e-9 m,
  t_b = last stamp with |w(t_k) − end of the last cutting move| <= 1e-9 m (DESIGN §9 literally: a rest
  at the start before the first move and at the end after the last one, e.g. the run's settle time, is
  inside the window; the TCP still vibrates there with the laser on).
- Cutting samples: q_i with t_a <= t_i <= t_b whose setpoint w(t_i) lies on Γ, i.e. within
  `ON_PATH_TOLERANCE_M` of Γ in XY and in z at that nearest point. This drops the rapids between cuts
  (and laser-off feed moves) without needing the laser state; a rapid that runs exactly along Γ would be
  counted (no program does that). The tolerance is 10x the planner's on-path accuracy (0.1 µm), so no
  cutting sample is lost; the price is the first ~1–3 ms of a rapid leaving a cut at rest, where the
  setpoint is still within 1 µm of the cut's end.
- Contour error e_i = min over segments of the XY distance from q_i to the segment; q_i is assigned to
  that nearest segment. Focus error f_i = z(q_i) − z of that segment at the XY-nearest point.
- Path speed: v_i = (polyline length of the fine samples within t_i ± W/2) / (time spanned), W = 1 ms,
  i.e. the mean of the step speeds |q_j − q_j−1| / Δt over one control period: single-step jitter
  averages out, and unlike the chord |q(t+W/2) − q(t−W/2)|/W (short by (vW/R)²/24, 0.13 % for R = 2 mm at
  21 m/min) it is biased only by the fine step, (vΔt/R)²/24.
  Compared with the programmed feed F of the setpoint's segment on the samples whose whole window has
  the setpoint cutting at F (|ẇ| within 0.1 % of F): ramps and exact stops are excluded, and
  `at_feed_fraction` says how much of the cutting samples that is. Without programmed feeds, F per
  segment is the largest setpoint speed on it (the planner holds F on cutting moves; a feed reduction
  is then not visible).
- Path lag (a TCP can stay on the geometry and still stop following the path): with P(x) the position along
  Γ of the XY-nearest point of x (arc length over the cutting moves in program order), the distance lag is
  d_i = P(w(t_i)) − P(q_i) (> 0: the TCP behind the setpoint), max and RMS over the cutting samples, and the
  time lag τ_i = t_i − (the first time the setpoint reached P(q_i)), max and RMS over the cutting samples with
  the setpoint at the programmed feed (near an exact stop the setpoint dwells on every position: no time lag).
- Scanner use: max |scanner state| per axis over the cutting stamps, also as % of the field half width.
  Saturation time: T · number of cutting stamps at which, on any axis, the scanner command (either end
  of its two-point PVA) exceeds the half width h, or the state is at the limit (|d| >= h (1 − 1e-9), h > 0).
- Run integrity (hybridpos.run_integrity): `run_complete`, `outcome`, the faults detected and the injected
  ones with their detection latency. An incomplete run is scored over what it recorded: its window ends at
  its last setpoint stamp when the setpoint never reached the end of the last cut.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hybridpos.config import config_from_dict, parse_yaml
from hybridpos.contract import NS_PER_S
from hybridpos.errors import BagError
from hybridpos.geometry import Arc, Segment, end_point, start_point
from hybridpos.nearest import SegmentIndex
from hybridpos.pva import Pva, PvaSegment
from hybridpos.recording import FineSeries, PvaSeries, Recording, VectorSeries
from hybridpos.run_integrity import DetectedFault, InjectedFault, run_integrity
from trajectory_node.gcode import Program, check_file, parse_program

WINDOW_TOLERANCE_M = 1e-7  # the planner puts setpoints on the geometry within 0.1 µm; rapids end within nm
ON_PATH_TOLERANCE_M = 1e-6
SPEED_WINDOW_S = 1e-3
AT_FEED_TOLERANCE = 1e-3
FIELD_LIMIT_TOLERANCE = 1e-9


@dataclass(frozen=True)
class ErrorStats:
    """Statistics of a non-negative error over the cutting samples (m); `at_s` is the time of the max."""

    max_m: float
    rms_m: float
    p95_m: float
    mean_m: float
    at_s: float
    n_samples: int

    @staticmethod
    def of(error_m: np.ndarray, times_ns: np.ndarray) -> ErrorStats:
        i = int(np.argmax(error_m))
        return ErrorStats(
            max_m=float(error_m[i]),
            rms_m=float(np.sqrt(np.mean(error_m**2))),
            p95_m=float(np.percentile(error_m, 95)),
            mean_m=float(np.mean(error_m)),
            at_s=float(times_ns[i]) / NS_PER_S,
            n_samples=int(error_m.size),
        )


@dataclass(frozen=True)
class SegmentScore:
    """Contour error of the samples nearest to one cutting segment (tcp_actual and tcp_true)."""

    index: int
    kind: str  # "line" | "arc"
    length_m: float
    radius_m: float | None
    line: int | None  # program line, when known
    feed_m_s: float | None
    n_samples: int
    max_m: float | None
    rms_m: float | None
    max_true_m: float | None
    rms_true_m: float | None


@dataclass(frozen=True)
class SpeedScore:
    """TCP path speed against the programmed feed where the setpoint runs at that feed."""

    window_s: float
    n_samples: int
    at_feed_fraction: float
    mean_m_s: float | None
    mean_deviation_pct: float | None
    rms_deviation_pct: float | None
    max_deviation_pct: float | None  # signed deviation of largest magnitude


@dataclass(frozen=True)
class PathLagScore:
    """How far (along the path) and how long the TCP is behind the setpoint; > 0 behind."""

    max_distance_m: float
    rms_distance_m: float
    max_time_s: float  # NaN (None in JSON) without samples at feed
    rms_time_s: float


@dataclass(frozen=True)
class ScannerScore:
    field_half_width_m: tuple[float, float, float]
    max_abs_m: tuple[float, float, float]
    use_pct: tuple[float | None, float | None, float | None]  # None where the field is 0 wide
    saturation_time_s: float
    saturation_time_per_axis_s: tuple[float, float, float]


@dataclass(frozen=True)
class Score:
    program_name: str
    run_complete: bool
    incomplete_reason: str
    outcome: str  # completed | degraded | failed (DESIGN §10)
    outcome_message: str
    bag_cut: bool
    window_start_s: float
    window_end_s: float
    cutting_time_s: float
    n_window_samples: int
    contour: ErrorStats
    contour_true: ErrorStats
    focus: ErrorStats  # of |f_i|
    focus_signed_mean_m: float
    speed: SpeedScore
    path_lag: PathLagScore
    scanner: ScannerScore
    segments: tuple[SegmentScore, ...]
    faults: tuple[DetectedFault, ...]
    faults_injected: tuple[InjectedFault, ...]

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (SI units, unit in every key); NaN becomes None."""
        plain: dict[str, Any] = _plain(dataclasses.asdict(self))
        return plain


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# --- geometry of many points -------------------------------------------------------------------


@dataclass(frozen=True)
class _Nearest:
    distance_m: np.ndarray  # XY distance to Γ, (N,)
    segment: np.ndarray  # index of the nearest segment, (N,)
    z_m: np.ndarray  # programmed z at the XY-nearest point, (N,)
    s_m: np.ndarray  # arc length of that point within its segment, (N,)


def _nearest(segments: Sequence[Segment], points_m: np.ndarray) -> _Nearest:
    """Nearest cutting segment of every point in the XY plane (the lowest index among equal distances), found
    through a spatial index of the segments (hybridpos.nearest: exact, linear in points + segments)."""
    n = len(points_m)
    if n == 0:
        return _Nearest(np.zeros(0), np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros(0))
    best_d, best_i, best_s = SegmentIndex(segments).nearest(points_m[:, :2])
    z = np.empty(n)
    for i, sel in _groups(best_i).items():
        z[sel] = segments[i].point(best_s[sel])[:, 2]
    return _Nearest(best_d, best_i, z, best_s)


def _groups(index: np.ndarray) -> dict[int, np.ndarray]:
    """Positions of each value of `index`, in order (one sort instead of a mask per value)."""
    order = np.argsort(index, kind="stable")
    parts = np.split(order, np.flatnonzero(np.diff(index[order])) + 1)
    return {int(index[p[0]]): p for p in parts if len(p)}


# --- setpoint and cutting time -------------------------------------------------------------------


def _setpoint_at(sp: PvaSeries, period_ns: int, times_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Setpoint w, ẇ at absolute times (quintic Hermite of the cycle covering each time) and a validity mask.

    A time t in (t_k, t_k+1] uses the command of cycle k; t = t_0 uses τ = 0 of cycle 0.
    """
    k = np.clip(np.searchsorted(sp.stamps_ns, times_ns, side="left") - 1, 0, len(sp.stamps_ns) - 1)
    tau_ns = times_ns - sp.stamps_ns[k]
    valid = (tau_ns >= 0) & (tau_ns <= period_ns)
    c = PvaSegment(0, period_ns / NS_PER_S, Pva(sp.p0, sp.v0, sp.a0), Pva(sp.p1, sp.v1, sp.a1)).coefficients()
    c = c[:, k]  # (6, N, 3)
    tau = (tau_ns / NS_PER_S)[:, None]
    p = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
    v = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])))
    return p, v, valid


def cutting_window_ns(sp: PvaSeries, period_ns: int, segments: Sequence[Segment],
                      complete: bool = True) -> tuple[int, int]:
    """[t_a, t_b]: first stamp with the setpoint at the first cut's start, last stamp at the last cut's end (for
    an incomplete run that never got there: its last stamp)."""
    if len(sp.stamps_ns) == 0:
        raise BagError("the recording has no /trajectory/setpoint messages: nothing to score")
    stamps = np.append(sp.stamps_ns, sp.stamps_ns[-1] + period_ns)
    positions = np.vstack([sp.p0, sp.p1[-1:]])
    d_start = np.linalg.norm(positions - start_point(segments[0]), axis=1)
    d_end = np.linalg.norm(positions - end_point(segments[-1]), axis=1)
    at_start, at_end = np.flatnonzero(d_start <= WINDOW_TOLERANCE_M), np.flatnonzero(d_end <= WINDOW_TOLERANCE_M)
    if not complete and at_end.size == 0:
        at_end = np.array([len(stamps) - 1])
    for hits, d, what in ((at_start, d_start, "start of the first"), (at_end, d_end, "end of the last")):
        if hits.size == 0:
            raise BagError(f"the setpoint never reaches the {what} cutting move (closest {d.min() * 1e6:.3f} µm): "
                           "the recording does not cover the program's cut")
    t_a, t_b = int(stamps[at_start[0]]), int(stamps[at_end[-1]])
    if t_b < t_a:
        raise BagError("the setpoint leaves the end of the last cutting move before it reaches the start of the "
                       "first: the recording does not cover the program's cut")
    return t_a, t_b


def _cutting_mask(times_ns: np.ndarray, window: tuple[int, int], sp: PvaSeries, period_ns: int,
                  segments: Sequence[Segment]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which times are cutting, the setpoint speed |ẇ| there and the segment the setpoint is on."""
    w, w_dot, valid = _setpoint_at(sp, period_ns, times_ns)
    candidate = np.flatnonzero(valid & (times_ns >= window[0]) & (times_ns <= window[1]))
    near = _nearest(segments, w[candidate])
    on_path = (near.distance_m <= ON_PATH_TOLERANCE_M) & (np.abs(w[candidate, 2] - near.z_m) <= ON_PATH_TOLERANCE_M)
    cutting = np.zeros(len(times_ns), dtype=bool)
    cutting[candidate[on_path]] = True
    segment = np.zeros(len(times_ns), dtype=np.intp)
    segment[candidate] = near.segment
    return cutting, np.linalg.norm(w_dot, axis=1), segment


# --- the parts of the score ------------------------------------------------------------------------


def _speed_score(fine: FineSeries, cutting: np.ndarray, setpoint_speed: np.ndarray, setpoint_segment: np.ndarray,
                 feeds_m_s: np.ndarray) -> SpeedScore:
    """v_i = polyline length of the samples in [t_i − W/2, t_i + W/2] / time they span, compared with F
    on the samples whose whole window has the setpoint cutting at F."""
    t = fine.times_ns
    length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(fine.points_m, axis=0), axis=1))])
    half_ns = round(SPEED_WINDOW_S * NS_PER_S / 2)
    a = np.searchsorted(t, t - half_ns, side="left")
    b = np.searchsorted(t, t + half_ns, side="right") - 1
    span_s = (t[b] - t[a]) / NS_PER_S
    feed = feeds_m_s[setpoint_segment]
    with np.errstate(invalid="ignore", divide="ignore"):
        speed = np.where(span_s > 0, (length[b] - length[a]) / span_s, np.nan)
        at_feed_here = cutting & (np.abs(setpoint_speed - feed) <= AT_FEED_TOLERANCE * feed)
    off_feed = np.concatenate([[0], np.cumsum(~at_feed_here)])  # off-feed samples in [a, b]: off[b+1] − off[a]
    at_feed = (off_feed[b + 1] - off_feed[a] == 0) & (span_s > 0)
    n = int(at_feed.sum())
    fraction = n / max(int(cutting.sum()), 1)
    if n == 0:
        return SpeedScore(SPEED_WINDOW_S, 0, fraction, None, None, None, None)
    dev_pct = 100.0 * (speed[at_feed] - feed[at_feed]) / feed[at_feed]
    return SpeedScore(
        window_s=SPEED_WINDOW_S,
        n_samples=n,
        at_feed_fraction=fraction,
        mean_m_s=float(np.mean(speed[at_feed])),
        mean_deviation_pct=float(np.mean(dev_pct)),
        rms_deviation_pct=float(np.sqrt(np.mean(dev_pct**2))),
        max_deviation_pct=float(dev_pct[np.argmax(np.abs(dev_pct))]),
    )


def _scanner_score(state: VectorSeries, command: PvaSeries, half_width_m: tuple[float, float, float],
                   window: tuple[int, int], sp: PvaSeries, period_ns: int,
                   segments: Sequence[Segment]) -> ScannerScore:
    h = np.asarray(half_width_m, dtype=float)
    on_state = _cutting_mask(state.stamps_ns, window, sp, period_ns, segments)[0]
    on_cmd = _cutting_mask(command.stamps_ns, window, sp, period_ns, segments)[0]
    d = np.abs(state.values[on_state])
    max_abs = d.max(axis=0) if len(d) else np.zeros(3)
    cmd_beyond = (np.abs(command.p0[on_cmd]) > h) | (np.abs(command.p1[on_cmd]) > h)
    state_at_limit = (d >= h * (1 - FIELD_LIMIT_TOLERANCE)) & (h > 0)
    saturated_stamps = [np.union1d(command.stamps_ns[on_cmd][cmd_beyond[:, j]],
                                   state.stamps_ns[on_state][state_at_limit[:, j]]) for j in range(3)]
    period_s = period_ns / NS_PER_S
    use = [float(100 * m / w) if w > 0 else None for m, w in zip(max_abs, h)]
    return ScannerScore(
        field_half_width_m=(float(h[0]), float(h[1]), float(h[2])),
        max_abs_m=(float(max_abs[0]), float(max_abs[1]), float(max_abs[2])),
        use_pct=(use[0], use[1], use[2]),
        saturation_time_s=len(np.unique(np.concatenate(saturated_stamps))) * period_s,
        saturation_time_per_axis_s=(len(saturated_stamps[0]) * period_s, len(saturated_stamps[1]) * period_s,
                                    len(saturated_stamps[2]) * period_s),
    )


def _path_lag(segments: Sequence[Segment], near: _Nearest, sp: PvaSeries, period_ns: int, times_ns: np.ndarray,
              at_feed: np.ndarray) -> PathLagScore:
    """Distance and time lag of the TCP samples (`near`: their nearest points, at `times_ns`) behind the setpoint;
    the time lag where `at_feed`."""
    start = np.concatenate([[0.0], np.cumsum([seg.length for seg in segments])])
    along_tcp = start[near.segment] + near.s_m
    w = _nearest(segments, _setpoint_at(sp, period_ns, times_ns)[0])
    along_setpoint = start[w.segment] + w.s_m
    distance = along_setpoint - along_tcp
    reached = np.maximum.accumulate(along_setpoint)
    first = np.clip(np.searchsorted(reached, along_tcp, side="left"), 0, len(times_ns) - 1)
    lag_s = ((times_ns - times_ns[first]) / NS_PER_S)[at_feed]
    return PathLagScore(float(distance.max()), float(np.sqrt(np.mean(distance**2))),
                        float(lag_s.max()) if lag_s.size else math.nan,
                        float(np.sqrt(np.mean(lag_s**2))) if lag_s.size else math.nan)


def _cutting_time_s(times_ns: np.ndarray, cutting: np.ndarray) -> float:
    """Σ Δt_i over the cutting samples; sample i stands for (t_i−1, t_i] (the first for one median step)."""
    dt = np.diff(times_ns)
    dt = np.concatenate([[np.median(dt) if dt.size else 0], dt])
    return float(dt[cutting].sum()) / NS_PER_S


def _rms(x: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(x**2))) if x.size else None


def _max(x: np.ndarray) -> float | None:
    return float(x.max()) if x.size else None


# --- the score ---------------------------------------------------------------------------------------


def attached_program(recording: Recording) -> Program:
    """The program attached to a run, read as the run read it: by the interpreter of its `interpreter` metadata
    (builtin when absent), with the kerf table of the attached configuration, so kerf-compensated programs are
    scored against the compensated path."""
    where = recording.program_name or "the recording"
    if not recording.program_text:
        raise BagError(f"{where}: no program attached; record the run with `hybridpos run` to score it")
    kerf = (config_from_dict(parse_yaml(recording.config_yaml), "attached configuration").kerf.kerf_width_m
            if recording.config_yaml else ())
    name = recording.program_name or "<attached program>"
    interpreter = recording.metadata.get("interpreter", "builtin")
    if interpreter == "builtin":
        return parse_program(recording.program_text, name, kerf_widths_m=kerf)
    with tempfile.TemporaryDirectory(prefix="hybridpos-score-") as tmp:
        path = Path(tmp) / Path(name).name
        path.write_text(recording.program_text)
        program, errors = check_file(path, name, kerf_widths_m=kerf, interpreter=interpreter)
    if errors:
        raise errors[0]
    assert program is not None
    return program


def attached_cutting_moves(recording: Recording) -> tuple[list[Segment], list[float], list[int | None]]:
    """Segments, programmed feeds and program lines of the laser-on moves of the program attached to a run."""
    program = attached_program(recording)
    cutting = [m for m in program.moves if m.laser_on]
    if not cutting:
        raise BagError(f"{program.name}: the attached program has no cutting (laser-on) move to score")
    return [m.segment for m in cutting], [m.feed_m_s for m in cutting], [m.line for m in cutting]


def attached_field_half_width_m(recording: Recording) -> tuple[float, float, float]:
    """scanner.field_half_width_m of the configuration attached to a run."""
    if not recording.config_yaml:
        raise BagError(f"{recording.program_name or 'the recording'}: no configuration attached; record the run "
                       "with `hybridpos run` to score it")
    return config_from_dict(parse_yaml(recording.config_yaml), "attached configuration").scanner.field_half_width_m


def score_recording(recording: Recording, segments: Sequence[Segment] | None = None, *,
                    field_half_width_m: tuple[float, float, float] | None = None,
                    feeds_m_s: Sequence[float] | None = None,
                    lines: Sequence[int | None] | None = None) -> Score:
    """Score one run: contour, focus, path speed and scanner use over the cutting samples (module docstring).

    `segments` are the cutting moves in program order, with optional programmed feeds and program lines;
    without them, the laser-on moves of the program attached to the run (with their feeds and lines).
    Without `field_half_width_m`, the scanner field of the attached configuration.
    """
    if segments is None:
        segments, feeds_m_s, lines = attached_cutting_moves(recording)
    if field_half_width_m is None:
        field_half_width_m = attached_field_half_width_m(recording)
    if not segments:
        raise ValueError("no cutting segments to score against")
    for name, seq in (("feeds_m_s", feeds_m_s), ("lines", lines)):
        if seq is not None and len(seq) != len(segments):
            raise ValueError(f"{name} has {len(seq)} entries for {len(segments)} segments")
    period_ns = recording.control_period_ns
    sp = recording.setpoint
    integrity = run_integrity(recording)
    window = cutting_window_ns(sp, period_ns, segments, integrity.run_complete)

    actual, true = recording.tcp_actual, recording.tcp_true
    cut_a, sp_speed, sp_segment = _cutting_mask(actual.times_ns, window, sp, period_ns, segments)
    same_times = np.array_equal(true.times_ns, actual.times_ns)  # the contract's layout: one pass serves both
    cut_t = cut_a if same_times else _cutting_mask(true.times_ns, window, sp, period_ns, segments)[0]
    if not cut_a.any() or not cut_t.any():
        raise BagError("no /tcp/actual or /machine/tcp_true sample lies in the cutting window: nothing to score")
    near_a = _nearest(segments, actual.points_m[cut_a])
    near_t = _nearest(segments, true.points_m[cut_t])
    focus_m = actual.points_m[cut_a, 2] - near_a.z_m

    if feeds_m_s is None:
        feeds = np.full(len(segments), np.nan)
        on = sp_segment[cut_a]
        np.fmax.at(feeds, on, sp_speed[cut_a])
    else:
        feeds = np.asarray(feeds_m_s, dtype=float)

    per_segment = []
    on_a, on_t, none = _groups(near_a.segment), _groups(near_t.segment), np.zeros(0, dtype=np.intp)
    for i, seg in enumerate(segments):
        e_a = near_a.distance_m[on_a.get(i, none)]
        e_t = near_t.distance_m[on_t.get(i, none)]
        per_segment.append(SegmentScore(
            index=i,
            kind="arc" if isinstance(seg, Arc) else "line",
            length_m=seg.length,
            radius_m=float(seg.radius_m) if isinstance(seg, Arc) else None,
            line=None if lines is None else lines[i],
            feed_m_s=float(feeds[i]) if np.isfinite(feeds[i]) else None,
            n_samples=int(e_a.size),
            max_m=_max(e_a), rms_m=_rms(e_a), max_true_m=_max(e_t), rms_true_m=_rms(e_t),
        ))

    return Score(
        program_name=recording.program_name,
        run_complete=integrity.run_complete,
        incomplete_reason=integrity.incomplete_reason,
        outcome=integrity.outcome,
        outcome_message=integrity.outcome_message,
        bag_cut=recording.cut,
        window_start_s=window[0] / NS_PER_S,
        window_end_s=window[1] / NS_PER_S,
        cutting_time_s=_cutting_time_s(actual.times_ns, cut_a),
        n_window_samples=int(((actual.times_ns >= window[0]) & (actual.times_ns <= window[1])).sum()),
        contour=ErrorStats.of(near_a.distance_m, actual.times_ns[cut_a]),
        contour_true=ErrorStats.of(near_t.distance_m, true.times_ns[cut_t]),
        focus=ErrorStats.of(np.abs(focus_m), actual.times_ns[cut_a]),
        focus_signed_mean_m=float(np.mean(focus_m)),
        speed=_speed_score(actual, cut_a, sp_speed, sp_segment, feeds),
        path_lag=_path_lag(segments, near_a, sp, period_ns, actual.times_ns[cut_a],
                           (np.abs(sp_speed - feeds[sp_segment]) <= AT_FEED_TOLERANCE * feeds[sp_segment])[cut_a]),
        scanner=_scanner_score(recording.scanner_state, recording.scanner_command, field_half_width_m,
                               window, sp, period_ns, segments),
        segments=tuple(per_segment),
        faults=integrity.faults,
        faults_injected=integrity.faults_injected,
    )
