"""Our parser against LinuxCNC's interpreter on one program: same moves, or errors on the same line.

Agreement (the issue's oracle): with both accepting, the same moves in the same order after dropping
zero-length ones (< 1e-9 m, which we drop with a note): the same kind (rapid, line, arc), program line and
plane; every end within 1e-9 m of LinuxCNC's canonical end; for arcs, the same centre, radius, start angle
and sweep (turns and direction) within 1e-9 m (angles as arc length: Δφ·r) as the circle our documented rule
(gcode.circle_arc) makes of LinuxCNC's canonical arc, and LinuxCNC's own centre within 1e-9 m plus what that
rule moves a centre: along the chord c, |r1² − r0²| / (2c) for the radius mismatch LinuxCNC allowed.
With both refusing, our first error on the line LinuxCNC stops at. We may refuse earlier or alone only for
what we refuse by design (BY_DESIGN). By design too, we skip a UTF-8 byte-order mark at the start of a program,
which LinuxCNC calls a bad character: LinuxCNC reads such a program without it.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from hybridpos.geometry import Arc, Line
from trajectory_node.gcode import BOM, ZERO_LENGTH_M, check_program
from trajectory_node.linuxcnc import LinuxCnc, canon_segment

TOLERANCE_M = 1e-9
BY_DESIGN = (
    "are not supported", "is not supported",  # features we refuse and name
    "program without motion",  # LinuxCNC runs an empty program
    "arc end is not on the arc",  # we run circles and allow max(2 µm, 1e-4·r); LinuxCNC runs spirals to 0.1 %
    "R-form full circle",  # LinuxCNC: "Current point same as end point of arc" (both refuse; ours may be earlier)
    "is not a finite number",  # LinuxCNC reads X followed by 400 nines as infinity and moves there
    "blend tolerance must be >= 0",  # LinuxCNC takes G64 P-1 as G64 without P
    "unknown code M1",  # M100-M199 run user programs in LinuxCNC (its gcode module accepts them all)
)


def _row(seg: Line | Arc) -> np.ndarray:
    if isinstance(seg, Line):
        return np.concatenate((seg.start, seg.end))
    return np.concatenate((seg.center, [seg.radius_m, seg.start_angle_rad, seg.sweep_rad, seg.normal_start_m,
                                         seg.normal_end_m]))


def compare(text: str, name: str, lc: LinuxCnc, kerf_widths_m: tuple[float, ...] = ()) -> str | None:
    """None when both agree (see the module docstring), else what differs."""
    ours, errors = check_program(text, name, kerf_widths_m=kerf_widths_m)
    with tempfile.TemporaryDirectory(prefix="oracle-") as tmp:
        path = Path(tmp) / "prog.ngc"
        path.write_text(text.removeprefix(BOM))
        canon = lc.canonical(path)
    if errors:
        first = str(errors[0])
        line = int(first.split(":")[1])
        by_design = any(reason in first for reason in BY_DESIGN)
        if canon.error is not None and canon.error[0] == line:
            return None
        if by_design and (canon.error is None or line <= canon.error[0]):
            return None
        return f"we refuse: {first}; LinuxCNC: {canon.error or 'accepts'}"
    assert ours is not None
    if canon.error is not None:
        return f"LinuxCNC refuses line {canon.error[0]}: {canon.error[1]}; we accept"
    position = [0.0, 0.0, 0.0]
    theirs = []
    for move in canon.moves:
        seg = canon_segment(position, move)
        if seg.length >= ZERO_LENGTH_M:
            theirs.append((move, seg, list(position)))
        position = list(move.end_m)
    if len(theirs) != len(ours.moves):
        return f"{len(ours.moves)} moves here, {len(theirs)} from LinuxCNC"
    for n, (mine, (move, seg, start)) in enumerate(zip(ours.moves, theirs)):
        where = f"move {n + 1} (line {mine.line})"
        if mine.line != move.line or mine.rapid != (move.kind == "traverse"):
            return f"{where}: line/kind {mine.line}/{mine.rapid} vs {move.line}/{move.kind}"
        if type(mine.segment) is not type(seg):
            return f"{where}: {type(mine.segment).__name__} vs {type(seg).__name__}"
        end = np.array(move.end_m)
        if np.abs(mine.segment.point(np.array(mine.segment.length)) - end).max() > TOLERANCE_M:
            return f"{where}: end {mine.segment.point(np.array(mine.segment.length))} vs {end}"
        if isinstance(seg, Arc):
            assert isinstance(mine.segment, Arc)
            if mine.segment.plane != seg.plane:
                return f"{where}: plane G{mine.segment.plane} vs G{seg.plane}"
            diff = np.abs(_row(mine.segment) - _row(seg))
            diff[4] = abs(math.remainder(mine.segment.start_angle_rad - seg.start_angle_rad, 2 * math.pi))
            diff[4:6] *= seg.radius_m
            if diff.max() > TOLERANCE_M:
                return f"{where}: arc {mine.segment} vs LinuxCNC's {seg}"
            i, j, _ = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}[seg.plane]
            r0 = math.hypot(start[i] - move.centre_m[0], start[j] - move.centre_m[1])
            r1 = math.hypot(end[i] - move.centre_m[0], end[j] - move.centre_m[1])
            chord = math.hypot(end[i] - start[i], end[j] - start[j])
            allowed = abs(r1 * r1 - r0 * r0) / (2.0 * chord) if chord >= ZERO_LENGTH_M else 0.0
            shift = math.hypot(mine.segment.center[i] - move.centre_m[0], mine.segment.center[j] - move.centre_m[1])
            if shift > TOLERANCE_M + allowed:
                return f"{where}: centre {shift:.3g} m from LinuxCNC's (the circle rule allows {allowed:.3g} m)"
    return None
