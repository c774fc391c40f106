"""Synthetic runs for the scoring tests, with known geometry and injected errors.

A synthetic run is a chain of pieces (cutting moves, rapids, dwells) traversed at constant speed, each
lasting a whole number of 1 ms cycles; the setpoint is the exact PVA of that chain at the ticks, the TCP is
the exact chain at 10 fine samples per cycle plus an injected error.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hybridpos.bagwriter import END_STAMP_KEY
from hybridpos.geometry import Arc, Line, Segment, end_point, start_point
from hybridpos.recording import FineSeries, PvaSeries, Recording, VectorSeries
from hybridpos.scoring import Score, score_recording

T_NS = 1_000_000
FINE_PER_CYCLE = 10
FIELD_M = (0.020, 0.020, 0.005)
MM = 1e-3
UM = 1e-6


@dataclass(frozen=True)
class Piece:
    """A constant-speed traversal of `seg` over `n_cycles` cycles, or a dwell at `seg`'s start (`dwell`)."""

    seg: Segment
    n_cycles: int
    dwell: bool = False


def move(seg: Segment, feed_m_s: float) -> Piece:
    return Piece(seg, max(1, round(seg.length / (feed_m_s * T_NS * 1e-9))))


def dwell(point: np.ndarray, n_cycles: int) -> Piece:
    p = np.asarray(point, dtype=float)
    return Piece(Line(p, p), n_cycles, dwell=True)


def line(x0: float, y0: float, x1: float, y1: float, z: float = 0.0) -> Line:
    return Line(np.array([x0, y0, z]), np.array([x1, y1, z]))


class Chain:
    """Position, velocity, acceleration and tangent of the pieces in sequence at absolute times (ns)."""

    def __init__(self, pieces: list[Piece]) -> None:
        self.pieces = pieces
        self.bounds_ns = np.concatenate([[0], np.cumsum([p.n_cycles for p in pieces])]) * T_NS

    @property
    def end_ns(self) -> int:
        return int(self.bounds_ns[-1])

    def piece_start_ns(self, i: int) -> int:
        return int(self.bounds_ns[i])

    def state(self, t_ns: np.ndarray, side: str = "right") -> tuple[np.ndarray, ...]:
        """p, v, a, unit XY tangent at times t; at a boundary `side` picks the piece starting ("right") or ending."""
        t_ns = np.asarray(t_ns)
        idx = np.clip(np.searchsorted(self.bounds_ns, t_ns, side=side) - 1, 0, len(self.pieces) - 1)
        p, v, a, tan = (np.zeros((len(t_ns), 3)) for _ in range(4))
        for i in np.unique(idx):
            sel, piece = idx == i, self.pieces[i]
            duration_s = piece.n_cycles * T_NS * 1e-9
            if piece.dwell:
                p[sel] = piece.seg.start
                continue
            speed = piece.seg.length / duration_s
            s = np.clip((t_ns[sel] - self.bounds_ns[i]) * 1e-9 * speed, 0.0, piece.seg.length)
            p[sel] = piece.seg.point(s)
            v[sel] = piece.seg.tangent(s) * speed
            a[sel] = piece.seg.curvature(s) * speed**2
            tan[sel] = piece.seg.tangent(s)
        norm = np.linalg.norm(tan[:, :2], axis=1, keepdims=True)
        return p, v, a, np.divide(tan, np.where(norm > 0, norm, 1.0))

    def fine_times_ns(self) -> np.ndarray:
        return np.arange(0, self.end_ns + 1, T_NS // FINE_PER_CYCLE, dtype=np.int64)


def normal_xy(tangent: np.ndarray) -> np.ndarray:
    """Left normal in the XY plane of unit XY tangents."""
    return np.stack([-tangent[:, 1], tangent[:, 0], np.zeros(len(tangent))], axis=1)


Injection = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]  # (t_ns, p, tangent) -> point


def recording(chain: Chain, actual: Injection | None = None, true: Injection | None = None,
              scanner_state: np.ndarray | None = None, scanner_cmd: np.ndarray | None = None) -> Recording:
    stamps = np.arange(0, chain.end_ns, T_NS, dtype=np.int64)
    p0, v0, a0, _ = chain.state(stamps, "right")
    p1, v1, a1, _ = chain.state(stamps + T_NS, "left")
    setpoint = PvaSeries(stamps, p0, v0, a0, p1, v1, a1)
    t = chain.fine_times_ns()
    p, _, _, tan = chain.state(t, "left")

    def fine(inject: Injection | None) -> FineSeries:
        return FineSeries(t, p.copy() if inject is None else inject(t, p, tan))

    k = len(stamps)
    zeros3 = VectorSeries(stamps, np.zeros((k, 3)))
    cmd = np.zeros((k, 3)) if scanner_cmd is None else scanner_cmd
    z = np.zeros((k, 3))
    return Recording(
        config_yaml="", program_name="synthetic", program_text="", metadata={END_STAMP_KEY: str(stamps[-1])},
        control_period_ns=T_NS,
        setpoint=setpoint, machine_command=setpoint,
        scanner_command=PvaSeries(stamps, cmd, z, z, cmd, z, z),
        scale_position=zeros3, scale_velocity=zeros3, specific_force=zeros3, drive_current=zeros3,
        tcp_true=fine(true), tcp_actual=fine(actual),
        scanner_state=VectorSeries(stamps, np.zeros((k, 3)) if scanner_state is None else scanner_state),
        tcp_error=zeros3,
    )


def offset_normal(delta_m: float) -> Injection:
    return lambda t, p, tan: p + delta_m * normal_xy(tan)


# Tangent line – arc – line: a quarter arc 8 mm long (R ≈ 5.09 mm) between a line along +x and one along +y;
# at FEED_M_S every piece lasts a whole number of cycles, so the synthetic speed is the same on all three.
R_ARC = 8 * MM / (math.pi / 2)
LINE_IN = line(0.0, 0.0, 10 * MM, 0.0)
ARC = Arc(np.array([10 * MM, R_ARC, 0.0]), R_ARC, -math.pi / 2, math.pi / 2, 0.0, 0.0)
LINE_OUT = line(10 * MM + R_ARC, R_ARC, 10 * MM + R_ARC, R_ARC + 10 * MM)
CONTOUR = [LINE_IN, ARC, LINE_OUT]
FEED_M_S = 0.1


def contour_chain(cut: list[Segment] = CONTOUR, lead_cycles: int = 20) -> Chain:
    """Dwell at the start, the cut at FEED_M_S, dwell at the end (no dwells for lead_cycles = 0)."""
    moves = [move(s, FEED_M_S) for s in cut]
    if lead_cycles == 0:
        return Chain(moves)
    return Chain([dwell(start_point(cut[0]), lead_cycles), *moves, dwell(end_point(cut[-1]), lead_cycles)])


def score(rec: Recording, segments: list[Segment], feeds_m_s: list[float] | None = None,
          lines: list[int | None] | None = None) -> Score:
    return score_recording(rec, segments, field_half_width_m=FIELD_M, feeds_m_s=feeds_m_s, lines=lines)


def serpentine(rows: int = 5) -> list[Segment]:
    """Rows of 20 mm lines joined by tangent R5 half circles: 2·rows segments."""
    segs: list[Segment] = []
    for i in range(rows):
        y = 10 * MM * i
        if i % 2 == 0:
            segs += [line(0.0, y, 20 * MM, y), Arc(np.array([20 * MM, y + 5 * MM, 0.0]), 5 * MM, -math.pi / 2,
                                                   math.pi, 0.0, 0.0)]
        else:
            segs += [line(20 * MM, y, 0.0, y), Arc(np.array([0.0, y + 5 * MM, 0.0]), 5 * MM, -math.pi / 2,
                                                   -math.pi, 0.0, 0.0)]
    return segs
