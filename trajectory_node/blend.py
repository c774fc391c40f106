"""G64 P blending: a non-tangent corner between two lines becomes a tangent fillet arc within tolerance P.

At a corner P with unit directions d1 (in) and d2 (out), deflection δ = ∠(d1, d2), a fillet of radius r
tangent to both lines touches them at distance l = r·tan(δ/2) from P and passes P at distance
e = r·(1/cos(δ/2) − 1). With e = P (the tolerance): r = P / (1/cos(δ/2) − 1); l is capped at half of
each line (neighbouring fillets never overlap), which shrinks r and e. The centre lies on the bisector,
C = P + (d2 − d1)/|d2 − d1| · r/cos(δ/2). Only corners in a G17/G18/G19 plane between feed moves of the same
laser state, with no dwell between, are blended; others stop at rest as in G61.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator

import numpy as np

from hybridpos.geometry import PLANE_AXES, Arc, Line, Segment
from trajectory_node.gcode import ZERO_LENGTH_M, Move, Program

MAX_BLEND_DEFLECTION_RAD = math.pi - 1e-3  # a near-reversal stops instead


def planned_segments(program: Program) -> tuple[list[Segment], list[int]]:
    """The geometry to drive and, per segment, the index of the move it belongs to (a fillet: the move
    before the corner)."""
    dwell_before = {d.before_move for d in program.dwells}
    pairs = list(blended_segments((m, i in dwell_before) for i, m in enumerate(program.moves)))
    return [seg for seg, _ in pairs], [owner for _, owner in pairs]


def blended_segments(moves: Iterable[tuple[Move, bool]]) -> Iterator[tuple[Segment, int]]:
    """(segment, index of its move) of the geometry to drive, for moves given with whether a dwell comes before
    each; a move's segments come once the next move is known (its fillet depends on it)."""
    prev: Move | None = None
    trim_start = 0.0
    i = -1
    for i, (move, dwell_before) in enumerate(moves):
        if prev is not None:
            fillet = None
            if (prev.blend_tolerance_m is not None and not prev.rapid and not move.rapid
                    and prev.laser_on == move.laser_on and isinstance(prev.segment, Line)
                    and isinstance(move.segment, Line) and not dwell_before):
                fillet = _fillet(prev.segment, move.segment, prev.blend_tolerance_m)
            if fillet is None and not trim_start:  # nothing blended at either end: the move as it is
                yield prev.segment, i - 1
            else:
                yield from _move_segments(prev, i - 1, trim_start, fillet)
            trim_start = fillet[1] if fillet is not None else 0.0
        prev = move
    if prev is not None:
        yield from _move_segments(prev, i, trim_start, None)


def _move_segments(move: Move, index: int, trim_start: float,
                   fillet: tuple[Arc, float] | None) -> Iterator[tuple[Segment, int]]:
    """The move's line (trimmed by the fillets before and after it) and the fillet after it."""
    seg = move.segment
    trim_end = fillet[1] if fillet is not None else 0.0
    if trim_start or trim_end:
        assert isinstance(seg, Line)  # fillets join lines only
        d = (seg.end - seg.start) / seg.length
        seg = Line(seg.start + d * trim_start, seg.end - d * trim_end)
        if seg.length >= ZERO_LENGTH_M:  # untrimmed moves are at least that long (the parser drops shorter)
            yield seg, index
    else:
        yield seg, index
    if fillet is not None:
        yield fillet[0], index


def _fillet(a: Line, b: Line, tolerance_m: float) -> tuple[Arc, float] | None:
    d1 = (a.end - a.start) / a.length
    d2 = (b.end - b.start) / b.length
    normal = np.cross(d1, d2)
    sin_defl = float(np.linalg.norm(normal))
    defl = math.atan2(sin_defl, float(d1 @ d2))
    if defl <= 1e-4 or defl > MAX_BLEND_DEFLECTION_RAD:
        return None  # tangent (passes anyway) or a reversal (stops)
    normal /= sin_defl
    plane = next((p for p, (_, _, k) in PLANE_AXES.items() if abs(abs(normal[k]) - 1.0) < 1e-9), None)
    if plane is None:
        return None
    i, j, k = PLANE_AXES[plane]
    half = 0.5 * defl
    radius = tolerance_m / (1.0 / math.cos(half) - 1.0)
    tangent_len = radius * math.tan(half)
    cap = 0.5 * min(a.length, b.length)
    if tangent_len > cap:
        tangent_len, radius = cap, cap / math.tan(half)
    corner = a.end
    bisector = (d2 - d1) / np.linalg.norm(d2 - d1)
    centre = corner + bisector * (radius / math.cos(half))
    start = corner - d1 * tangent_len
    a0 = math.atan2(start[j] - centre[j], start[i] - centre[i])
    sweep = defl if normal[k] > 0 else -defl
    return Arc(centre, radius, a0, sweep, float(corner[k]), float(corner[k]), plane), tangent_len
