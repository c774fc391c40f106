"""LinuxCNC's own interpreter as a front end (`--interpreter linuxcnc`): its canonical moves become our Program.

Two processes of the unpacked LinuxCNC (trajectory_node.linuxcnc_tree) read the program side by side:
- LinuxCNC's `gcode` module in linuxcnc_worker.py: every STRAIGHT_TRAVERSE, STRAIGHT_FEED and ARC_FEED as
  doubles with its program line, SET_FEED_RATE, SELECT_PLANE, DWELL, the modal codes, and the error (code and
  line) where the interpreter stops;
- the standalone `rs274`, started and followed by the worker: the same canonical calls in execution order,
  printed with 4 decimals. It is read for what the module does not report: the spindle calls (M3/M4 = laser
  on, M5 = off, DESIGN §5; with cutter compensation the interpreter holds a move back, so only the call order
  tells which moves an M5 follows), S, and the path-control tolerance of G64 P. Its coordinates must match the
  module's to its 4 decimals, move by move, or the two are out of step (an error, never silently).
The worker's records are read line by line as they are written (bounded memory, the interpreters run while we
build moves).
Arcs become circles through both ends (gcode.circle_arc); zero-length moves are dropped with a note; G43
tool-length offsets are accepted and noted as having no effect (canonical moves carry no tool length);
moves of axes other than X Y Z, and arcs outside the XY/XZ/YZ planes, are refused. Errors read
`PROGRAM:LINE:1: message (LinuxCNC)` (LinuxCNC reports no column).
"""

from __future__ import annotations

import math
import shutil
import subprocess
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hybridpos.config import Travel
from hybridpos.errors import ProgramError
from hybridpos.geometry import PLANE_AXES, Line, Segment
from trajectory_node.gcode import (
    INCH_M,
    ZERO_LENGTH_M,
    Dwell,
    Move,
    Program,
    check_readable,
    circle_arc,
    program_of,
    read_program_text,
    segment_outside_travel,
)
from trajectory_node.linuxcnc_tree import SYSTEM_PYTHON, LinuxCncTree, ensure_tree

WORKER = Path(__file__).with_name("linuxcnc_worker.py")
_PLANES = {1: 17, 2: 19, 3: 18}  # CANON_PLANE XY, YZ, XZ
_ENDED = (1, 2, 3)  # INTERP_EXIT (M2/M30), INTERP_EXECUTE_FINISH, INTERP_ENDFILE
_NO_END = "File ended with no percent sign or program end"
_OUT_OF_STEP = ("rs274 and LinuxCNC's gcode module give different moves here (tool changes and other "
                "machine-specific steps differ between them): the LinuxCNC front end cannot follow this program; try "
                "--interpreter builtin")


@dataclass(slots=True)
class CanonMove:
    """One canonical move of LinuxCNC's interpreter, in m (converted from the module's inches)."""

    kind: str  # "traverse" | "feed" | "arc"
    line: int
    end_m: tuple[float, float, float]  # on the machine: work and G92 offsets and XY rotation applied
    plane: int  # 17, 18, 19
    centre_m: tuple[float, float] = (0.0, 0.0)  # arcs: first and second axis of the plane
    turn: int = 0  # arcs: > 0 counter-clockwise, < 0 clockwise, |turn| − 1 extra full turns
    feed_m_s: float = 0.0  # the programmed F in force (0: none)
    path_mode: int = 610  # 610 G61, 611 G61.1, 640 G64


@dataclass
class Canon:
    """What LinuxCNC's interpreter made of a program: its moves, dwells, notes and the error it stopped at."""

    moves: list[CanonMove]
    dwells: list[tuple[int, float, int]]  # (before move index, seconds, line)
    notes: list[tuple[int, str]]  # (line, note)
    error: tuple[int, str] | None  # (line, message)


def tool_table_text(kerf_widths_m: Sequence[float]) -> str:
    """LinuxCNC's tool table for the kerf widths (tool n = D n = kerf_widths_m[n − 1]); diameters in inch,
    the machine unit of an interpreter without an INI file."""
    return "".join(f"T{n} P{n} D{w / INCH_M!r}\n" for n, w in enumerate(kerf_widths_m, start=1))


class LinuxCnc:
    """A running `gcode`-module worker for one tool table; `canonical(path)` per program. A context manager."""

    def __init__(self, kerf_widths_m: Sequence[float] = (), tree: LinuxCncTree | None = None) -> None:
        self.tree = tree or ensure_tree()
        self.dir = Path(tempfile.mkdtemp(prefix="hybridpos-linuxcnc-"))
        self.tool_table = self.dir / "tool.tbl"
        self.tool_table.write_text(tool_table_text(kerf_widths_m))
        self.env = self.tree.environment(self.dir)
        self._worker = subprocess.Popen(
            [str(SYSTEM_PYTHON), "-P", "-s", str(WORKER), str(self.tool_table), str(self.dir / "worker.var"), "G21",
             str(self.tree.rs274)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=self.env,
            cwd=self.dir, bufsize=1 << 16)

    def __enter__(self) -> LinuxCnc:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._worker.poll() is None:
            assert self._worker.stdin is not None and self._worker.stdout is not None
            self._worker.stdin.close()
            self._worker.stdout.close()  # a worker still writing (a read stopped early) ends on the broken pipe
            try:
                self._worker.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._worker.kill()
                self._worker.wait()
        shutil.rmtree(self.dir, ignore_errors=True)

    def records(self, path: Path, follow_rs274: bool = False) -> Iterator[list[str]]:
        """The worker's records for one program, split into words, up to and including its `E` record; with
        `follow_rs274`, rs274's S and K records among them (see linuxcnc_worker.py)."""
        assert self._worker.stdin is not None and self._worker.stdout is not None
        self._worker.stdin.write(f"{'rs274' if follow_rs274 else ''}\t{Path(path).resolve()}\n")
        self._worker.stdin.flush()
        for text in self._worker.stdout:
            tag = text[0]
            words = text.split(" ", 3) if tag == "E" else text[:-1].split(" ", 1) if tag == "K" else text.split()
            yield words
            if words[0] == "E":
                return
        raise ProgramError(f"{path}:0:0: LinuxCNC's interpreter crashed on this program (exit "
                           f"{self._worker.wait()}); try it with `--interpreter builtin`")

    def events(self, path: Path, follow_rs274: bool = False) -> Iterator[CanonMove | tuple[str, int, object]]:
        """LinuxCNC's canonical moves of the program file `path` as they come, with ("dwell", line, seconds),
        ("note", line, text) and, last if the interpreter stopped at an error, ("error", line, message). With
        `follow_rs274`, also ("state", 0, (laser on or None, S or None, G64 P in m or None)) before the moves it
        applies to, and, last, ("stop", line, message) if rs274 parts ways with the module at a move."""
        path_mode, plane, feed = 610, 17, 0.0
        axes = PLANE_AXES[plane]
        error: tuple[str, int, object] | None = None
        stop: str | None = None  # rs274 does not give the next move (K)
        place = _Placement()
        for w in self.records(path, follow_rs274):  # read to the end (the E record), even after an error
            tag = w[0]
            if error is not None and tag != "E":
                continue
            if (tag == "F" or tag == "A") and feed == 0.0:  # the module starts with F1 where LinuxCNC has F0
                error = ("error", int(w[1]), "Cannot do a feed move (G1, G2, G3) with zero feed rate")
            elif tag == "F" or tag == "T":
                if stop is not None:
                    error = ("stop", int(w[1]), stop)
                    continue
                raw = [float(w[2]) * INCH_M, float(w[3]) * INCH_M, float(w[4]) * INCH_M]
                yield CanonMove("traverse" if tag == "T" else "feed", int(w[1]), place.point(raw), plane,
                                feed_m_s=feed, path_mode=path_mode)
            elif tag == "A":
                end3, centre3 = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
                end3[axes[0]], end3[axes[1]], end3[axes[2]] = (float(w[n]) * INCH_M for n in (2, 3, 7))
                centre3[axes[0]], centre3[axes[1]] = float(w[4]) * INCH_M, float(w[5]) * INCH_M
                if place.rotation_deg and plane != 17:
                    error = ("error", int(w[1]), "arcs outside G17 under an XY rotation (G10 L2 R) are not supported")
                    continue
                if stop is not None:
                    error = ("stop", int(w[1]), stop)
                    continue
                centre = place.point(centre3)
                yield CanonMove("arc", int(w[1]), place.point(end3), plane, (centre[axes[0]], centre[axes[1]]),
                                int(w[6]), feed, path_mode)
            elif tag == "S":
                laser, power, tolerance = w[1:4]
                yield ("state", 0, (None if laser == "-" else laser == "1", None if power == "-" else float(power),
                                    None if tolerance == "-" else float(tolerance)))
            elif tag == "K":
                stop = f"{w[1]} (at or after this line)" if len(w) > 1 and w[1] else _OUT_OF_STEP
            elif tag == "G" or tag == "Q":
                offset = (float(w[1]) * INCH_M, float(w[2]) * INCH_M, float(w[3]) * INCH_M)
                if tag == "G":
                    place.g5x = offset
                else:
                    place.g92 = offset
            elif tag == "W":
                place.rotation_deg = float(w[1])
            elif tag == "M":
                path_mode = int(w[4])
            elif tag == "R":  # converted by the module with the units of its SET_FEED_RATE call (emccanon's rule)
                feed = float(w[1]) * INCH_M / 60.0
            elif tag == "P":
                if int(w[1]) not in _PLANES:
                    error = error or ("error", 0, "arcs in the UV, UW and VW planes (G17.1-G19.1) are not supported")
                plane = _PLANES.get(int(w[1]), 17)
                axes = PLANE_AXES[plane]
            elif tag == "D":
                yield ("dwell", int(w[1]), float(w[2]))
            elif tag == "O":
                yield ("note", int(w[1]), "G43 tool-length offset accepted; it has no effect on a laser (the "
                                          "canonical moves carry no tool length)")
            elif tag == "X":
                error = error or ("error", int(w[1]), "moves of axes other than X, Y, Z (A B C U V W) are not "
                                                      "supported")
            elif tag == "E":
                code, stop_line = int(w[1]), int(w[2])
                message = w[3].strip() if len(w) > 3 else f"error {code}"
                if message.startswith(_NO_END):
                    yield ("note", stop_line or 1, "the program ends without M2, M30 or %: LinuxCNC calls that an "
                                                   "error; read here as the end of the program")
                elif code not in _ENDED:
                    error = error or ("error", stop_line, message)
        if error is not None:
            yield error

    def canonical(self, path: Path) -> Canon:
        """All of `events(path)` at once (see Canon)."""
        canon = Canon([], [], [], None)
        for event in self.events(path):
            if isinstance(event, CanonMove):
                canon.moves.append(event)
            elif event[0] == "dwell":
                canon.dwells.append((len(canon.moves), float(event[2]), event[1]))  # type: ignore[arg-type]
            elif event[0] == "note":
                canon.notes.append((event[1], str(event[2])))
            else:
                canon.error = (event[1], str(event[2]))
        return canon


_NO_OFFSET = (0.0, 0.0, 0.0)


@dataclass
class _Placement:
    """Program to machine coordinates as AXIS places LinuxCNC's canonical moves: rotate(p + g92) + g5x."""

    g5x: tuple[float, float, float] = _NO_OFFSET
    g92: tuple[float, float, float] = _NO_OFFSET
    rotation_deg: float = 0.0

    def point(self, p: list[float]) -> tuple[float, float, float]:
        if not self.rotation_deg and self.g92 == _NO_OFFSET and self.g5x == _NO_OFFSET:
            return p[0], p[1], p[2]
        x, y, z = p[0] + self.g92[0], p[1] + self.g92[1], p[2] + self.g92[2]
        if self.rotation_deg:
            c, s = math.cos(math.radians(self.rotation_deg)), math.sin(math.radians(self.rotation_deg))
            x, y = x * c - y * s, x * s + y * c
        return x + self.g5x[0], y + self.g5x[1], z + self.g5x[2]


def canon_segment(start: list[float], move: CanonMove, start_array: np.ndarray | None = None) -> Segment:
    """Our geometry of one canonical move starting at `start` (m); a line starts with `start_array` if one is given
    (the end array of the line before, equal to `start`)."""
    if move.kind != "arc":
        return Line(np.array(start) if start_array is None else start_array, np.array(move.end_m))
    return circle_arc(start, list(move.end_m), move.centre_m[0], move.centre_m[1], move.plane, move.turn)


@dataclass
class Reading:
    """What a read of a program through LinuxCNC found besides its moves and dwells (filled as it goes)."""

    notes: list[str]
    errors: list[ProgramError]
    saw_laser: bool = False  # a spindle call (M3/M4/M5) came


def interpret(path: str | Path, name: str | None = None, *, kerf_widths_m: Sequence[float] = (),
              travel: Travel | None = None, rapid_velocity_m_s: float = math.inf,
              tree: LinuxCncTree | None = None) -> tuple[Program | None, list[ProgramError]]:
    """Run the program file through LinuxCNC's interpreter; return (program, []) or (None, [the error])."""
    path = Path(path)
    name = name or str(path)
    text = read_program_text(path)
    reading = Reading([], [])
    items = list(read_items(path, name, reading, kerf_widths_m=kerf_widths_m, travel=travel,
                            rapid_velocity_m_s=rapid_velocity_m_s, tree=tree))
    if reading.errors:
        return None, reading.errors
    return program_of(name, text, items, reading.notes, every_feed_move_cuts=not reading.saw_laser), []


def read_items(path: str | Path, name: str, reading: Reading, *, kerf_widths_m: Sequence[float] = (),
               travel: Travel | None = None, rapid_velocity_m_s: float = math.inf, every_feed_move_cuts: bool = False,
               tree: LinuxCncTree | None = None) -> Iterator[Move | Dwell]:
    """The program's moves and dwells as LinuxCNC's interpreter reads them, in program order while both of its
    processes run (bounded memory); none after an error, which goes to `reading.errors` (as notes to
    `reading.notes`). Laser states as programmed, unless `every_feed_move_cuts` (see gcode.ProgramReader)."""
    path = Path(path)
    check_readable(path)
    with LinuxCnc(kerf_widths_m, tree) as lc:
        yield from _items(lc.events(path, follow_rs274=True), name, reading, travel, rapid_velocity_m_s,
                          every_feed_move_cuts)


def _items(events: Iterator[CanonMove | tuple[str, int, object]], name: str, reading: Reading,
           travel: Travel | None, rapid_velocity_m_s: float, every_feed_move_cuts: bool) -> Iterator[Move | Dwell]:
    bounds = travel.bounds() if travel is not None else None
    laser_on = False
    spindle: bool | None = None  # rs274's state for the next move: spindle (None: no call yet), S, G64 P
    power: float | None = None
    blend_tolerance_m: float | None = None
    n_moves, last_line = 0, 1
    position = [0.0, 0.0, 0.0]
    start_array = None  # position as the end array of the line given last (else None)
    for move in events:
        if type(move) is not CanonMove:
            kind, line, value = move  # type: ignore[misc]
            if kind == "state":
                spindle, power, blend_tolerance_m = value  # type: ignore[misc]
            elif kind == "error":
                reading.errors.append(ProgramError(f"{name}:{line or last_line}:1: {value} (LinuxCNC)"))
                return
            elif kind == "stop":
                reading.errors.append(ProgramError(f"{name}:{line}:1: {value}"))
                return
            elif kind == "note":
                reading.notes.append(f"{name}:{line}:1: {value}")
            elif float(value) > 0.0:  # type: ignore[arg-type]
                yield Dwell(n_moves, float(value), line, laser_on)  # type: ignore[arg-type]
            continue
        if spindle is not None:
            reading.saw_laser = True
        laser_on = bool(spindle)
        rapid = move.kind == "traverse"
        end = list(move.end_m)
        if move.kind != "arc" and math.dist(position, end) < ZERO_LENGTH_M:
            reading.notes.append(f"{name}:{move.line}:1: zero-length move dropped")
            continue
        segment = canon_segment(position, move, start_array)
        outside = segment_outside_travel(segment, position, end, bounds)
        if outside is not None:
            reading.errors.append(ProgramError(f"{name}:{move.line}:1: {outside[2]}"))
            return
        yield Move(segment, rapid, rapid_velocity_m_s if rapid else move.feed_m_s,
                   laser_on or (every_feed_move_cuts and not rapid), move.line, move.path_mode == 611,
                   blend_tolerance_m if move.path_mode == 640 else None, power)
        n_moves += 1
        last_line = move.line
        position = end
        start_array = segment.end if isinstance(segment, Line) else None
    if not n_moves:
        reading.errors.append(ProgramError(f"{name}:1:1: program without motion: LinuxCNC's interpreter gave no move"))
