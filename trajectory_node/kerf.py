"""Kerf (cutter radius) compensation G41/G42 in the XY plane, as LinuxCNC's interpreter does it.

A port of LinuxCNC's rs274ngc (interp_convert.cc: convert_straight_comp1/2, convert_arc_comp1/2;
interp_queue.cc: move_endpoint_and_flush), so our path equals LinuxCNC's to rounding (the differential test
checks it against LinuxCNC). Symbols as there: r the kerf radius (half the kerf width), side +1 left (G41),
−1 right (G42); "current" (cx, cy) is the compensated tool point after the last move, "programmed" (opx, opy)
the programmed point. The last compensated move waits in a queue until the next move shows the corner:
- entry (first move after G41/G42): a line ends r to the side of the programmed end, perpendicular to the
  line (it must be longer than r); an arc ends r off the programmed end along its radius (its chord must
  be longer than r);
- convex corner (deflection β > 0.05 rad): a corner arc of radius r about the programmed corner is inserted
  (a G0 goes straight there instead);
- concave corner (β < −0.05 rad): the queued move's end is pulled back to where the offset paths meet
  (line–line at r / tan((β + π)/2), line–arc, arc–line and arc–arc by circle intersection); a corner the
  tool cannot fit in is an error ("... cannot be reached by the tool without gouging");
- tangent or collinear: the queued move is released as it is;
- G40: the queued move is released; the exit move then runs from the compensated point to the programmed
  end; it must be a line.
Arcs inside which the tool cuts must have a radius larger than r. Units: m; angles rad.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

HALF_PI = math.pi / 2
TWO_PI = 2 * math.pi
TOLERANCE_CONCAVE_CORNER = 0.05  # rad (LinuxCNC)
TOLERANCE_EQUAL = 1e-4  # LinuxCNC's test of cos(A) in an entry arc
ARC_GROWTH_TOLERANCE = (0.0254, 0.001)  # rad, mm / inch programs: LinuxCNC compares a sweep with a length
RADIUS_BUG_TOLERANCE_M = 1e-5
# an arc radius equal to the kerf radius in exact arithmetic (G-code's round numbers meet there) is a tie
# whatever the rounding in metres: it counts as "not less than", as LinuxCNC computing in program units has it
RADIUS_TIE_M = 1e-13


class KerfError(Exception):
    """A compensation that cannot be made (the message says why, in LinuxCNC's words)."""


@dataclass
class Queued:
    """A compensated move waiting for the next one (its end may still move), or a dwell between them."""

    kind: str  # "line" | "arc" | "dwell"
    rapid: bool
    end: list[float]  # x, y, z (m)
    payload: tuple[Any, ...]  # what the parser needs to make the Move (or the Dwell) once it is released
    direction: tuple[float, float] = (0.0, 0.0)  # lines: the programmed direction (LinuxCNC's dx, dy)
    centre: tuple[float, float] = (0.0, 0.0)  # arcs
    turn: int = 0
    original_turns: float = 0.0  # arcs: sweep as first computed (0: the end may move freely)


def find_turn(x1: float, y1: float, cx: float, cy: float, turn: int, x2: float, y2: float) -> float:
    """Signed sweep of an arc from (x1, y1) to (x2, y2) about (cx, cy) (LinuxCNC's find_turn)."""
    if turn == 0:
        return 0.0
    alpha = math.atan2(y1 - cy, x1 - cx)
    beta = math.atan2(y2 - cy, x2 - cx)
    if turn > 0:
        if beta <= alpha:
            beta += TWO_PI
        return beta - alpha + (turn - 1) * TWO_PI
    if alpha <= beta:
        alpha += TWO_PI
    return beta - alpha + (turn + 1) * TWO_PI


def _inside(side: int, turn: int) -> bool:
    """The tool cuts on the inside of the arc (LinuxCNC's TOOL_INSIDE_ARC)."""
    return (side > 0 and turn > 0) or (side < 0 and turn < 0)


class Compensator:
    """The compensation state of one program; `release(q)` gets every queued item in program order."""

    def __init__(self, release: Callable[[Queued], None]) -> None:
        self.release = release
        self.side = 0
        self.radius = 0.0
        self.first_move = True
        self.current = [0.0, 0.0, 0.0]
        self.programmed = [0.0, 0.0, 0.0]
        self.queue: list[Queued] = []
        self.endpoint: tuple[float, float] | None = None
        self.inch = False  # the program's units (one of LinuxCNC's tolerances depends on them)

    @property
    def active(self) -> bool:
        return self.side != 0 and self.radius > 0.0

    def on(self, side: int, radius_m: float, position: list[float]) -> None:
        if self.side != 0:
            raise KerfError("Cannot turn cutter radius comp on when on (give G40 first)")
        if radius_m < 0.0:  # a negative width switches the side (LinuxCNC)
            side, radius_m = -side, -radius_m
        self.side, self.radius, self.first_move = side, radius_m, True
        self.current, self.programmed = list(position), list(position)

    def off(self) -> None:
        """G40: release the queued move where it stands."""
        if self.active and not self.first_move:
            self._move_endpoint_and_flush(self.current[0], self.current[1])
            self._dequeue()
        self.side, self.first_move = 0, True

    def dwell(self, payload: tuple[Any, ...]) -> None:
        if self.queue:
            self.queue.append(Queued("dwell", False, [], payload))
        else:
            self.release(Queued("dwell", False, [], payload))

    def finish(self) -> None:
        """The end of the program: release what waits."""
        self._dequeue()

    # --- the queue (interp_queue.cc) ------------------------------------------------------------------

    def _enqueue(self, q: Queued) -> None:
        self.queue.append(q)

    def _dequeue(self) -> None:
        self.endpoint = None
        queue, self.queue = self.queue, []
        for q in queue:
            self.release(q)

    def _set_endpoint(self, x: float, y: float) -> None:
        self.endpoint = (x, y)

    def _move_endpoint_and_flush(self, x: float, y: float) -> None:
        for q in self.queue:
            if q.kind == "arc":
                r1 = math.hypot(q.end[0] - q.centre[0], q.end[1] - q.centre[1])
                r2 = math.hypot(x - q.centre[0], y - q.centre[1])
                if abs(r1 - r2) > RADIUS_BUG_TOLERANCE_M:
                    raise KerfError(f"BUG: cutter compensation has generated an invalid arc with mismatched radii "
                                    f"r1 {r1 * 1e3:f} r2 {r2 * 1e3:f} mm")
                if q.original_turns != 0.0 and self.endpoint is not None:
                    l2 = find_turn(self.endpoint[0], self.endpoint[1], q.centre[0], q.centre[1], q.turn, x, y)
                    if abs(l2) > abs(q.original_turns) + ARC_GROWTH_TOLERANCE[self.inch]:
                        raise KerfError("Arc move in concave corner cannot be reached by the tool without gouging")
                q.end[0], q.end[1] = x, y
            elif q.kind == "line":
                if self.endpoint is not None:
                    dot = q.direction[0] * (x - self.endpoint[0]) + q.direction[1] * (y - self.endpoint[1])
                    if dot < 0.0:
                        what = "Straight traverse" if q.rapid else "Straight feed"
                        raise KerfError(f"{what} in concave corner cannot be reached by the tool without gouging")
                q.end[0], q.end[1] = x, y
        self._dequeue()
        self._set_endpoint(x, y)

    # --- lines ------------------------------------------------------------------------------------------

    def straight(self, rapid: bool, px: float, py: float, pz: float, payload: tuple[Any, ...]) -> None:
        if self.first_move:
            self._straight_entry(rapid, px, py, pz, payload)
        else:
            self._straight_corner(rapid, px, py, pz, payload)
        self.programmed = [px, py, pz]

    def _straight_entry(self, rapid: bool, px: float, py: float, pz: float, payload: tuple[Any, ...]) -> None:
        cx, cy = self.current[0], self.current[1]
        r = self.radius
        if math.hypot(px - cx, py - cy) <= r:
            raise KerfError(f"Length of cutter compensation entry move is not greater than the tool radius "
                            f"(kerf radius {r * 1e3:g} mm)")
        alpha = math.atan2(py - cy, px - cx) + (HALF_PI if self.side > 0 else -HALF_PI)
        end_x, end_y = px + r * math.cos(alpha), py + r * math.sin(alpha)
        self._set_endpoint(cx, cy)
        self._enqueue(Queued("line", rapid, [end_x, end_y, pz], payload, (math.cos(alpha), math.sin(alpha))))
        self.first_move = False
        self.current = [end_x, end_y, pz]

    def _straight_corner(self, rapid: bool, px: float, py: float, pz: float, payload: tuple[Any, ...]) -> None:
        cx, cy, cz = self.current
        opx, opy = self.programmed[0], self.programmed[1]
        if px == opx and py == opy:  # no XY motion
            self._enqueue(Queued("line", rapid, [cx, cy, pz], payload, (px - opx, py - opy)))
            self.current = [cx, cy, pz]
            return
        side, r = self.side, self.radius
        small = TOLERANCE_CONCAVE_CORNER
        theta = math.atan2(cy - opy, cx - opx)
        alpha = math.atan2(py - opy, px - opx)
        if side > 0:
            if theta < alpha:
                theta += TWO_PI
            beta = theta - alpha - HALF_PI
            gamma = HALF_PI
        else:
            if alpha < theta:
                alpha += TWO_PI
            beta = alpha - theta - HALF_PI
            gamma = -HALF_PI
        end_x, end_y = px + r * math.cos(alpha + gamma), py + r * math.sin(alpha + gamma)
        mid_x, mid_y = opx + r * math.cos(alpha + gamma), opy + r * math.sin(alpha + gamma)
        front = self.queue[0] if self.queue else None
        if beta < -small or beta > math.pi + small:
            concave = True
        else:  # the "h" shape: over a round top, then down beside it; stay above and outside
            concave = (beta > math.pi - small and front is not None and front.kind == "arc"
                       and ((side < 0 and front.turn > 0) or (side > 0 and front.turn < 0)))
        if not concave and beta > small:  # convex: an arc of radius r around the corner (a G0 goes straight)
            self._move_endpoint_and_flush(cx, cy)
            if rapid:
                self._enqueue(Queued("line", True, [mid_x, mid_y, cz], payload, (0.0, 0.0)))
            else:
                self._enqueue(Queued("arc", False, [mid_x, mid_y, cz], payload, centre=(opx, opy),
                                     turn=-1 if side > 0 else 1))
            self._dequeue()
            self._set_endpoint(mid_x, mid_y)
        elif concave:
            if front is None or front.kind != "arc":  # line -> line
                halfcorner = (beta + math.pi) / 2.0
                if halfcorner == 0.0:
                    raise KerfError("Zero degree inside corner is invalid for cutter compensation")
                retreat = r / math.tan(halfcorner)
                mid_x = cx + retreat * math.cos(theta + gamma)
                mid_y = cy + retreat * math.sin(theta + gamma)
            else:  # arc -> line (the queued arc is the compensated one)
                mid_x, mid_y = self._arc_line_corner(front, px, py, opx, opy)
            self._move_endpoint_and_flush(mid_x, mid_y)
        else:  # collinear, or a tangent arc -> line
            self._dequeue()
            self._set_endpoint(cx, cy)
        self._enqueue(Queued("line", rapid, [end_x, end_y, pz], payload, (px - opx, py - opy)))
        self.current = [end_x, end_y, pz]

    def _arc_line_corner(self, prev: Queued, px: float, py: float, opx: float, opy: float) -> tuple[float, float]:
        side, r = self.side, self.radius
        oldrad = math.hypot(prev.centre[1] - prev.end[1], prev.centre[0] - prev.end[0])
        base_dir = math.atan2(py - opy, px - opx)
        theta = base_dir + HALF_PI if prev.turn > 0 else base_dir - HALF_PI
        phi = math.atan2(prev.centre[1] - opy, prev.centre[0] - opx)
        inside = _inside(side, prev.turn)
        oldrad_uncomp = oldrad + r if inside else oldrad - r
        d = oldrad_uncomp * math.cos(theta - phi)  # distance to the old centre, perpendicular to the new line
        l = (d - r if inside else d + r) / oldrad  # noqa: E741 (LinuxCNC's name)
        if l > 1.0 or l < -1.0:
            raise KerfError("Arc to straight motion makes a corner the compensated tool can't fit in without gouging")
        if inside:
            angle = (-math.acos(l) if prev.turn > 0 else math.acos(l)) + theta + math.pi
        else:
            angle = (math.acos(l) if prev.turn > 0 else -math.acos(l)) + theta + math.pi
        return prev.centre[0] + oldrad * math.cos(angle), prev.centre[1] + oldrad * math.sin(angle)

    # --- arcs -------------------------------------------------------------------------------------------

    def arc(self, ccw: bool, centre: tuple[float, float], turn: int, px: float, py: float, pz: float,
            payload: tuple[Any, ...]) -> None:
        """An arc to the programmed end (px, py) about the programmed `centre` (computed from the programmed
        start: the tool point for the entry arc, the programmed point after it)."""
        if self.first_move:
            self._arc_entry(centre, turn, px, py, pz, payload)
        else:
            self._arc_corner(ccw, centre, turn, px, py, pz, payload)
        self.programmed = [px, py, pz]

    def _check_arc_radius(self, arc_radius: float, turn: int) -> None:
        if _inside(self.side, turn) and arc_radius <= self.radius + RADIUS_TIE_M:
            raise KerfError(f"Tool radius not less than arc radius with comp (arc radius {arc_radius * 1e3:g} mm, "
                            f"kerf radius {self.radius * 1e3:g} mm)")

    def _arc_entry(self, centre: tuple[float, float], turn: int, end_x: float, end_y: float, end_z: float,
                   payload: tuple[Any, ...]) -> None:
        cx, cy = self.current[0], self.current[1]
        r, side = self.radius, self.side
        if math.hypot(end_x - cx, end_y - cy) <= r:
            raise KerfError("Radius of cutter compensation entry arc is not greater than the tool radius")
        self._check_arc_radius(math.hypot(centre[0] - cx, centre[1] - cy), turn)
        centre_x, centre_y = centre
        if _inside(side, turn):
            gamma = math.atan2(centre_y - end_y, centre_x - end_x)
        else:
            gamma = math.atan2(end_y - centre_y, end_x - centre_x)
        self.first_move = False
        end_x, end_y = end_x + r * math.cos(gamma), end_y + r * math.sin(gamma)
        b_len = math.hypot(cy - end_y, cx - end_x) / 2.0
        ab_ang = math.atan2(centre_y - end_y, centre_x - end_x)
        a_ang = math.atan2(cy - end_y, cx - end_x) - ab_ang
        if abs(math.cos(a_ang)) < TOLERANCE_EQUAL:
            raise KerfError("Tool radius not less than arc radius with comp")
        c_len = b_len / math.cos(a_ang)
        centre_x, centre_y = end_x + c_len * math.cos(ab_ang), end_y + c_len * math.sin(ab_ang)
        self._enqueue(Queued("arc", False, [end_x, end_y, end_z], payload, centre=(centre_x, centre_y), turn=turn,
                             original_turns=find_turn(cx, cy, centre_x, centre_y, turn, end_x, end_y)))
        self.current = [end_x, end_y, end_z]

    def _arc_corner(self, ccw: bool, centre: tuple[float, float], turn: int, end_x: float, end_y: float,
                    end_z: float, payload: tuple[Any, ...]) -> None:
        opx, opy = self.programmed[0], self.programmed[1]
        cx, cy, cz = self.current
        side, r = self.side, self.radius
        centre_x, centre_y = centre
        small = TOLERANCE_CONCAVE_CORNER
        arc_radius = math.hypot(centre_x - end_x, centre_y - end_y)
        theta = math.atan2(cy - opy, cx - opx)
        theta = theta - HALF_PI if side > 0 else theta + HALF_PI
        delta = math.atan2(centre_y - opy, centre_x - opx)
        alpha = delta - HALF_PI if ccw else delta + HALF_PI
        beta = theta - alpha if side > 0 else alpha - theta
        if beta > 1.5 * math.pi:
            beta -= TWO_PI
        elif beta < -HALF_PI:
            beta += TWO_PI
        if (side > 0 and ccw) or (side < 0 and not ccw):  # cutting inside the arc
            gamma = math.atan2(centre_y - end_y, centre_x - end_x)
            if arc_radius <= r + RADIUS_TIE_M:
                raise KerfError(f"Tool radius not less than arc radius with comp (arc radius {arc_radius * 1e3:g} "
                                f"mm, kerf radius {r * 1e3:g} mm)")
        else:
            gamma = math.atan2(end_y - centre_y, end_x - centre_x)
            delta += math.pi
        new_end_x, new_end_y = end_x + r * math.cos(gamma), end_y + r * math.sin(gamma)
        main = Queued("arc", False, [new_end_x, new_end_y, end_z], payload, centre=(centre_x, centre_y), turn=turn,
                      original_turns=find_turn(opx, opy, centre_x, centre_y, turn, end_x, end_y))
        front = self.queue[0] if self.queue else None
        if beta < -small or beta > math.pi + small or (abs(beta - math.pi) < small and not _inside(side, turn)):
            # concave (or the convex corner atop an "m" or an "h": LinuxCNC treats it so)
            if front is None or front.kind != "arc":  # line -> arc
                cy_ = arc_radius * math.sin(beta - HALF_PI)
                if _inside(side, turn):
                    dist = arc_radius - r
                    l = (cy_ + r) / dist  # noqa: E741
                    if l > 1.0 or l < -1.0:
                        raise KerfError("Arc move in concave corner cannot be reached by the tool without gouging")
                    angle = theta + math.asin(l) if turn > 0 else theta - math.asin(l)
                else:
                    dist = arc_radius + r
                    l = (cy_ - r) / dist  # noqa: E741
                    if l > 1.0 or l < -1.0:
                        raise KerfError("Arc move in concave corner cannot be reached by the tool without gouging")
                    angle = theta + math.pi - math.asin(l) if turn > 0 else theta + math.pi + math.asin(l)
                mid_x, mid_y = centre_x + dist * math.cos(angle), centre_y + dist * math.sin(angle)
            else:  # arc -> arc
                oldrad = math.hypot(front.centre[1] - front.end[1], front.centre[0] - front.end[0])
                newrad = arc_radius - r if _inside(side, turn) else arc_radius + r
                arc_cc = math.hypot(front.centre[1] - centre_y, front.centre[0] - centre_x)
                if oldrad == 0 or arc_cc == 0:
                    raise KerfError("Arc to arc motion is invalid because the arcs have the same center")
                a = (oldrad**2 + arc_cc**2 - newrad**2) / (2 * oldrad * arc_cc)
                if a > 1.0 or a < -1.0:
                    raise KerfError("Arc to arc motion makes a corner the compensated tool can't fit in without "
                                    "gouging")
                pullback = math.acos(a)
                cc_dir = math.atan2(centre_y - front.centre[1], centre_x - front.centre[0])
                if _inside(side, front.turn):
                    direction = cc_dir + pullback if turn > 0 else cc_dir - pullback
                else:
                    direction = cc_dir - pullback if turn > 0 else cc_dir + pullback
                mid_x = front.centre[0] + oldrad * math.cos(direction)
                mid_y = front.centre[1] + oldrad * math.sin(direction)
            self._move_endpoint_and_flush(mid_x, mid_y)
        elif beta > small:  # convex: an arc of radius r around the corner first
            mid_x, mid_y = opx + r * math.cos(delta), opy + r * math.sin(delta)
            self._dequeue()
            self._enqueue(Queued("arc", False, [mid_x, mid_y, cz], payload, centre=(opx, opy),
                                 turn=-1 if side > 0 else 1))
            self._dequeue()
            self._set_endpoint(mid_x, mid_y)
        else:  # tangent
            self._dequeue()
            self._set_endpoint(cx, cy)
        self._enqueue(main)
        self.current = [new_end_x, new_end_y, end_z]
