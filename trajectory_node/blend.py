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

import numpy as np

from hybridpos.geometry import PLANE_AXES, Arc, Line, Segment
from trajectory_node.gcode import ZERO_LENGTH_M, Program

MAX_BLEND_DEFLECTION_RAD = math.pi - 1e-3  # a near-reversal stops instead


def planned_segments(program: Program) -> tuple[list[Segment], list[int]]:
    """The geometry to drive and, per segment, the index of the move it belongs to (a fillet: the move
    before the corner)."""
    moves = program.moves
    dwell_before = {d.before_move for d in program.dwells}
    fillets: dict[int, tuple[Arc, float]] = {}  # after move i: the fillet and its tangent distance l
    for i in range(len(moves) - 1):
        a, b = moves[i], moves[i + 1]
        if (a.blend_tolerance_m is None or a.rapid or b.rapid or a.laser_on != b.laser_on
                or not isinstance(a.segment, Line) or not isinstance(b.segment, Line) or i + 1 in dwell_before):
            continue
        fillet = _fillet(a.segment, b.segment, a.blend_tolerance_m)
        if fillet is not None:
            fillets[i] = fillet
    if not fillets:
        return [m.segment for m in moves], list(range(len(moves)))
    segments: list[Segment] = []
    owners: list[int] = []
    for i, move in enumerate(moves):
        seg = move.segment
        trim_start = fillets[i - 1][1] if i - 1 in fillets else 0.0
        trim_end = fillets[i][1] if i in fillets else 0.0
        if trim_start or trim_end:
            assert isinstance(seg, Line)  # fillets join lines only
            d = (seg.end - seg.start) / seg.length
            seg = Line(seg.start + d * trim_start, seg.end - d * trim_end)
        if seg.length >= ZERO_LENGTH_M:
            segments.append(seg)
            owners.append(i)
        if i in fillets:
            segments.append(fillets[i][0])
            owners.append(i)
    return segments, owners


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
