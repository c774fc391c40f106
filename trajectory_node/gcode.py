"""G-code (an RS274/NGC subset) to exact path geometry, with errors that say where and what.

Words are a letter and a number, case-insensitive, spaces optional (`g1x10y0` is valid); `( )` and `;`
comments, N numbers and `%` markers are accepted. Supported: G0 G1 G2 G3 (I/J/K centre, incremental by
default, absolute after G90.1; R form; full circles with I/J/K; helical arcs; P turns), G4 P dwell (s),
G17 G18 G19, G20 G21, G90 G91, G90.1 G91.1, G61 (exact path, the default), G61.1 (exact stop), G64 P
(blend tolerance), F (per minute, in program units), S (laser power), M3/M4 laser on, M5 off, M2/M30 end.
Codes that CAM output carries but that change nothing here (G40 G49 G54 G80 G94 G98 G99, M6 M7 M8 M9, T)
are accepted and ignored with a note. Modal state and the order of execution within a block follow
RS274/NGC: F, S, T, M3–M5, M7–M9, G4, plane, units, path control, distance modes, motion, M2/M30.

The machine starts at rest at (0, 0, 0); the first move starts there. Inside, everything is SI (m, s).
Every problem is reported as `PROGRAM:LINE:COL: message` (a ProgramError), never as a traceback.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hybridpos.config import Travel
from hybridpos.errors import ProgramError
from hybridpos.geometry import PLANE_AXES, Arc, Line, Segment
from trajectory_node.kerf import Compensator, KerfError, Queued

MM_M = 1e-3
INCH_M = 25.4e-3
ZERO_LENGTH_M = 1e-9  # moves shorter than this are dropped with a note
ARC_TOLERANCE_M = 2e-6  # |r_end − r_start| allowed, or ARC_TOLERANCE_REL·r if larger
ARC_TOLERANCE_REL = 1e-4
TWO_PI = 2.0 * math.pi
BOM = "\ufeff"
READ_CHUNK_CHARS = 1 << 20


@dataclass(slots=True)
class Move:
    """One programmed move (G0/G1/G2/G3) as exact geometry (m) with the modal state it runs in. Not to be changed
    once made (dataclasses.replace makes a changed copy); not frozen, as a frozen one costs 4 times as much to
    make (1.7 against 0.3 µs; a 100 000-line program makes 78 000)."""

    segment: Segment
    rapid: bool  # G0
    feed_m_s: float  # F for feed moves; for rapids the rapid limit (inf: as fast as the planner's limits)
    laser_on: bool  # cutting: between M3/M4 and M5, or every feed move of a program without M3/M4/M5
    line: int  # 1-based program line
    exact_stop: bool  # G61.1 active
    blend_tolerance_m: float | None  # G64 P active (None: G61/G61.1, corners stop at rest)
    power: float | None = None  # S, last given


@dataclass(frozen=True, slots=True)
class Dwell:
    """G4: stay at rest for `duration_s` before move `before_move` (len(moves): at the end)."""

    before_move: int
    duration_s: float
    line: int
    laser_on: bool


@dataclass(frozen=True)
class Program:
    name: str
    text: str
    moves: tuple[Move, ...]
    notes: tuple[str, ...]  # "PROGRAM:LINE:COL: note"
    dwells: tuple[Dwell, ...] = ()

    def cutting_segments(self) -> list[Segment]:
        """Geometry of the laser-on moves, in program order."""
        return [m.segment for m in self.moves if m.laser_on]

    @property
    def cutting_length_m(self) -> float:
        return float(sum(m.segment.length for m in self.moves if m.laser_on))


class _BlockError(Exception):
    def __init__(self, col: int, message: str, line: int | None = None) -> None:
        super().__init__(message)
        self.col, self.message, self.line = col, message, line  # line: of an earlier block (a released move)


# --- codes ------------------------------------------------------------------------------------
# G and M codes are keyed by 10 × their number (G61.1 -> 611). Each entry: (modal group, action), where the
# action is "use", "note: why it is ignored" or "refuse: why".
_G: dict[int, tuple[str, str]] = {
    0: ("motion", "use"), 10: ("motion", "use"), 20: ("motion", "use"), 30: ("motion", "use"),
    800: ("motion", "note: canned-cycle cancel (no canned cycles; the motion mode is cleared)"),
    40: ("nonmodal", "use"),
    170: ("plane", "use"), 180: ("plane", "use"), 190: ("plane", "use"),
    200: ("units", "use"), 210: ("units", "use"),
    900: ("distance", "use"), 910: ("distance", "use"),
    901: ("arc_distance", "use"), 911: ("arc_distance", "use"),
    610: ("path", "use"), 611: ("path", "use"), 640: ("path", "use"),
    400: ("cutter", "use"), 410: ("cutter", "use"), 411: ("cutter", "use"), 420: ("cutter", "use"),
    421: ("cutter", "use"),
    490: ("tool_length", "note: tool-length offset off (none is applied)"),
    540: ("coordinates", "note: work coordinate system 1 (the machine frame's work zero)"),
    940: ("feed_mode", "note: units-per-minute feed (the only mode)"),
    980: ("return", "note: canned-cycle return mode (no canned cycles)"),
    990: ("return", "note: canned-cycle return mode (no canned cycles)"),
}
_G_REFUSED: dict[int, str] = {
    50: "cubic splines", 51: "quadratic splines", 52: "NURBS",
    70: "lathe diameter mode", 80: "lathe radius mode",
    100: "setting offsets", 280: "reference-point return", 281: "reference-point setting",
    300: "reference-point return", 301: "reference-point setting",
    330: "threading", 331: "rigid tapping",
    381: "probing", 382: "probing", 383: "probing", 384: "probing",
    385: "probing",
    430: "tool-length offsets", 431: "tool-length offsets", 432: "tool-length offsets",
    530: "machine-coordinate moves",
    550: "work coordinate systems other than G54", 560: "work coordinate systems other than G54",
    570: "work coordinate systems other than G54", 580: "work coordinate systems other than G54",
    590: "work coordinate systems other than G54", 591: "work coordinate systems other than G54",
    592: "work coordinate systems other than G54", 593: "work coordinate systems other than G54",
    730: "canned cycles", 760: "canned cycles",
    **{code: "canned cycles" for code in range(810, 900, 10)},
    920: "coordinate offsets", 921: "coordinate offsets", 922: "coordinate offsets",
    923: "coordinate offsets", 930: "inverse-time feed", 950: "feed per revolution",
    960: "constant surface speed",
}
_M: dict[int, tuple[str, str]] = {
    20: ("stop", "use"), 300: ("stop", "use"),
    30: ("laser", "use"), 40: ("laser", "use"), 50: ("laser", "use"),
    60: ("tool", "note: tool change (no tools)"),
    70: ("coolant", "note: coolant/assist gas (not modelled)"),
    80: ("coolant", "note: coolant/assist gas (not modelled)"),
    90: ("coolant", "note: coolant/assist gas (not modelled)"),
}
_M_REFUSED: dict[int, str] = {
    0: "program pause", 10: "optional pause", 600: "pallet-change pause",
    980: "subroutine calls", 990: "subroutine returns",
}
_LETTER_REFUSED: dict[str, str] = {
    "A": "rotary axes (A)", "B": "rotary axes (B)", "C": "rotary axes (C)",
    "U": "extra axes (U)", "V": "extra axes (V)", "W": "extra axes (W)",
    "H": "tool-length offset numbers (H)",
    "L": "L words (G10, canned-cycle repeats)", "Q": "Q words (canned cycles)",
    "O": "O-words (subroutines, loops, conditionals)",
}
_CHAR_REFUSED: dict[str, str] = {
    "[": "expressions in [ ]", "#": "# parameters", "/": "block-delete lines (/)", "<": "named parameters (< >)",
}
_AXES = "XYZ"
_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}
_OFFSETS = "IJK"
_MODAL_LETTERS = frozenset("FSTNPRIJKXYZD")

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)"
_TOKEN = re.compile(rf"[ \t]*(?:([A-Za-z])[ \t]*({_NUMBER})|(\S))", re.ASCII)
_WORD = rf"[A-DF-NP-Z]{_NUMBER}"  # not E (X1E9: an exponent) nor O (O-word syntax)
_PLAIN = re.compile(rf"{_WORD}(?: {_WORD})*", re.ASCII)  # words one space apart, upper case: as CAM writes them
_NONFINITE = re.compile(r"[ \t]*[-+]?(?:inf|nan)", re.IGNORECASE)


def _code_key(number: str) -> int | None:
    value = float(number)
    if not math.isfinite(value * 10):
        return None
    key = round(value * 10)
    return key if abs(value * 10 - key) < 1e-6 else None


def _code_name(letter: str, number: str) -> str:
    value = float(number)
    return f"{letter}{value:g}"


def _strip_comments(text: str) -> tuple[str, int | None]:
    """Replace `( )` and `;` comments by spaces (columns stay); return the text and an unclosed '(' column."""
    out = list(text)
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == ";":
            out[i:] = " " * (n - i)
            break
        if c == "(":
            close = text.find(")", i + 1)
            if close < 0:
                return "".join(out), i + 1
            out[i:close + 1] = " " * (close + 1 - i)
            i = close + 1
            continue
        i += 1
    return "".join(out), None


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    """(LETTER, number text, 1-based column) for every word of one line (comments already blanked)."""
    words: list[tuple[str, str, int]] = []
    written = text
    if text.isascii():  # upper-casing keeps the columns
        text = text.upper()
        if _PLAIN.fullmatch(text):  # the common line, read by splitting (the words the loop below finds)
            col = 1
            for word in text.split(" "):
                words.append((word[0], word[1:], col))
                col += len(word) + 1
            return words
    word_end = -1
    for m in _TOKEN.finditer(text):
        letter, number, bad = m.groups()
        if bad is None:
            if letter == "O" or letter == "o":  # the rest of the line is O-word syntax
                raise _BlockError(m.start(1) + 1, f"{_LETTER_REFUSED['O']} are not supported")
            if (letter == "E" or letter == "e") and m.start(1) == word_end:  # X1e9: E right after a number
                _exponent(written, words[-1], number, m.end())
            words.append((letter.upper(), number, m.start(1) + 1))
            word_end = m.end()
            continue
        col = m.start(3) + 1
        if bad == BOM:
            raise _BlockError(col, "a byte-order mark (U+FEFF) is only allowed at the very start of the program "
                              "(remove it; an editor saving as 'UTF-8 with BOM' writes one there)")
        if bad in _CHAR_REFUSED:
            raise _BlockError(col, f"{_CHAR_REFUSED[bad]} are not supported")
        if bad.isalpha():
            upper = bad.upper()
            if _NONFINITE.match(text, m.end(3)):
                raise _BlockError(col, f"{upper} has a non-finite number (give a finite decimal number)")
            if upper in _LETTER_REFUSED:
                raise _BlockError(col, f"{_LETTER_REFUSED[upper]} are not supported")
            rest = text[m.end(3):]
            pos = m.end(3) + len(rest) - len(rest.lstrip(" \t"))  # the next non-blank character
            if pos < len(text) and text[pos] in _CHAR_REFUSED:
                raise _BlockError(pos + 1, f"{_CHAR_REFUSED[text[pos]]} are not supported")
            raise _BlockError(col, f"word {upper} has no number (write e.g. {upper}10.5)")
        if bad == "%":
            raise _BlockError(col, "'%' is only allowed alone on a line (program start/end marker)")
        raise _BlockError(col, f"unexpected character {bad!r} (expected a word: a letter and a number)")
    return words


def _exponent(line: str, word: tuple[str, str, int], exponent: str, end: int) -> None:
    """Refuse `X1e9` as a number on X (LinuxCNC reads X1 and an E word), with its decimal writing."""
    letter, number, col = word
    value = float(f"{number}e{exponent}")
    decimal = f"{value:.12f}".rstrip("0").rstrip(".") if 1e-6 <= abs(value) < 1e12 or value == 0 else None
    raise _BlockError(col, f"{line[col - 1:end]}: exponent notation is not RS274/NGC; write {letter} as a decimal "
                      "number" + (f" ({letter}{decimal})" if decimal else ""))


@dataclass
class _State:
    position_m: list[float]
    motion: int | None = None  # 0, 10, 20, 30 (G0..G3) or None after G80 / at start
    plane: int = 17
    unit_m: float = MM_M
    absolute: bool = True
    arc_absolute: bool = False
    exact_stop: bool = False
    blend_tolerance_m: float | None = None
    feed: float | None = None  # F as written (program units per minute)
    power: float | None = None
    laser_on: bool = False
    ended: bool = False
    arc_not_allowed: bool = False  # the move after G40 must be a line (LinuxCNC)


class _Parser:
    def __init__(self, name: str, travel: Travel | None, rapid_velocity_m_s: float,
                 kerf_widths_m: tuple[float, ...] = (), every_feed_move_cuts: bool = False) -> None:
        self.name = name
        self.every_feed_move_cuts = every_feed_move_cuts
        self.kerf_widths_m = kerf_widths_m
        self.comp = Compensator(self.release)
        self.tool_m = [0.0, 0.0, 0.0]  # where the last released move ends (with kerf compensation, not position_m)
        self.tool_array: np.ndarray | None = None  # tool_m as the end array of the line released last (else None)
        self.bounds = travel.bounds() if travel is not None else None
        self.rapid_velocity_m_s = rapid_velocity_m_s
        self.state = _State([0.0, 0.0, 0.0])
        self.n_moves = 0
        self.out: list[Move | Dwell] = []  # released, not yet handed out by items()
        self.notes: list[str] = []
        self.errors: list[ProgramError] = []
        self.saw_laser_code = False
        self.code_cache: dict[tuple[str, str], tuple[str, int, str, str | None]] = {}  # (group, key, name, note)

    def where(self, line: int, col: int) -> str:
        return f"{self.name}:{line}:{col}"

    def note(self, line: int, col: int, message: str) -> None:
        self.notes.append(f"{self.where(line, col)}: {message}")

    def items(self, lines: Iterable[str]) -> Iterator[Move | Dwell]:
        """The program's moves and dwells in order, as each line is read; none once an error was found (the
        rest is still read for its errors). Moves carry the laser state as programmed (see Program)."""
        percent_seen = False
        for lineno, raw in enumerate(lines, start=1):
            if lineno == 1 and raw.startswith(BOM):  # a UTF-8 byte-order mark, as some editors write it
                raw = raw[1:]
            stripped = raw.strip()
            if self.state.ended:
                if stripped:
                    self.note(lineno, 1, "lines after the program end are ignored")
                    break
                continue
            if stripped == "%":
                if percent_seen:
                    self.state.ended = True
                percent_seen = True
                continue
            if not stripped:
                continue
            try:
                text = raw
                if "(" in text or ";" in text:
                    text, unclosed = _strip_comments(text)
                    if unclosed is not None:
                        raise _BlockError(unclosed, "unclosed comment: '(' without ')' on this line")
                    if not text.strip():
                        continue
                self.block(_tokenize(text), lineno)
            except _BlockError as exc:
                self.errors.append(ProgramError(f"{self.where(exc.line or lineno, exc.col)}: {exc.message}"))
            except ArithmeticError as exc:  # numbers so large that the geometry overflows
                self.errors.append(ProgramError(f"{self.where(lineno, 1)}: cannot compute this move ({exc}); "
                                                "check the magnitude of its numbers"))
            if self.out:
                yield from self._hand_out()
        try:
            self.comp.finish()
        except _BlockError as exc:
            self.errors.append(ProgramError(f"{self.where(exc.line or 1, exc.col)}: {exc.message}"))
        yield from self._hand_out()
        if not self.errors and not self.n_moves:
            self.errors.append(ProgramError(f"{self.where(1, 1)}: program without motion: no G0, G1, G2 or "
                                            "G3 move (give at least one move)"))

    def _hand_out(self) -> list[Move | Dwell]:
        out, self.out = ([] if self.errors else self.out), []
        return out

    def run(self, text: str) -> Program | None:
        items = list(self.items(text.splitlines()))
        if self.errors:
            return None
        return program_of(self.name, text, items, self.notes, every_feed_move_cuts=not self.saw_laser_code)

    # --- one block --------------------------------------------------------------------------
    def block(self, words: list[tuple[str, str, int]], line: int) -> None:
        st = self.state
        groups: dict[str, tuple[int, str, int]] = {}  # group -> (key, name, col)
        values: dict[str, tuple[float, int]] = {}
        for letter, number, col in words:
            if letter in "GM":
                self.code(letter, number, col, groups, line)
                continue
            if letter not in _MODAL_LETTERS:
                raise _BlockError(col, f"{_LETTER_REFUSED[letter]} are not supported" if letter in _LETTER_REFUSED
                                  else f"unknown word {letter}")
            value = float(number)
            if not math.isfinite(value):
                raise _BlockError(col, f"{letter}{number[:12]}... is not a finite number")
            if letter in values and letter != "N":
                raise _BlockError(col, f"word {letter} appears twice in one block")
            values[letter] = (value, col)
        values.pop("N", None)

        if "F" in values:
            f, col = values["F"]
            if f <= 0.0:
                raise _BlockError(col, f"F{f:g} must be > 0 (feed in {self.units_name()}/min)")
            st.feed = f
        if "S" in values:
            st.power = values["S"][0]
        if "T" in values:
            self.note(line, values["T"][1], "T ignored (no tools)")
        laser = groups.get("laser")
        if laser is not None:
            self.saw_laser_code = True
            st.laser_on = laser[0] in (30, 40)
        if "D" in values and groups.get("cutter", (400,))[0] == 400:
            raise _BlockError(values["D"][1], "D word with no G41, G42, G41.1 or G42.1 to use it")
        if "nonmodal" in groups:  # G4
            self.dwell(values, groups["nonmodal"][2], line)
        if "plane" in groups:
            plane = groups["plane"][0] // 10
            if self.comp.side and plane != st.plane:
                raise _BlockError(groups["plane"][2], "Cannot change planes with cutter radius compensation on")
            st.plane = plane
        if "units" in groups:
            st.unit_m = INCH_M if groups["units"][0] == 200 else MM_M
        if "cutter" in groups:
            self.cutter(groups["cutter"], values)
        if "path" in groups:
            self.path_control(groups["path"], values, line)
        if "distance" in groups:
            st.absolute = groups["distance"][0] == 900
        if "arc_distance" in groups:
            st.arc_absolute = groups["arc_distance"][0] == 901
        if values or "motion" in groups:
            self.motion(groups.get("motion"), values, line, words)
        if "stop" in groups:
            st.ended = True

    def units_name(self) -> str:
        return "inch" if self.state.unit_m == INCH_M else "mm"

    def code(self, letter: str, number: str, col: int, groups: dict[str, tuple[int, str, int]],
             line: int) -> None:
        entry = self.code_cache.get((letter, number))
        if entry is None:  # first seen: looked up once (a code we refuse or do not know is not kept)
            name, key = _code_name(letter, number), _code_key(number)
            table, refused = (_G, _G_REFUSED) if letter == "G" else (_M, _M_REFUSED)
            if key in refused:
                raise _BlockError(col, f"{name} is not supported: {refused[key]}")
            if key not in table:
                raise _BlockError(col, f"unknown code {name}")
            group, action = table[key]
            entry = (group, key, name, action[6:] if action.startswith("note: ") else None)
            self.code_cache[(letter, number)] = entry
        group, key, name, note = entry
        if group in groups:
            raise _BlockError(col, f"{name} and {groups[group][1]} are in the same modal group ({group}); "
                              "give only one per block")
        groups[group] = (key, name, col)
        if note is not None:
            self.note(line, col, f"{name} ignored: {note}")

    def dwell(self, values: dict[str, tuple[float, int]], col: int, line: int) -> None:
        if "P" not in values:
            raise _BlockError(col, "G4 needs P (dwell time in seconds)")
        p, pcol = values.pop("P")
        if p < 0.0:
            raise _BlockError(pcol, f"G4 P{p:g}: dwell time must be >= 0 s")
        if p > 0.0:
            self.comp.dwell((p, line, self.state.laser_on))

    def path_control(self, code: tuple[int, str, int], values: dict[str, tuple[float, int]], line: int) -> None:
        st = self.state
        key, _, col = code
        st.exact_stop = key == 611
        st.blend_tolerance_m = None
        if key == 640:
            if "P" not in values:
                self.note(line, col, "G64 without P: corners stop at rest (give P to blend)")
                return
            p, pcol = values.pop("P")
            if p < 0.0:
                raise _BlockError(pcol, f"G64 P{p:g}: blend tolerance must be >= 0")
            st.blend_tolerance_m = p * st.unit_m if p > 0.0 else None

    # --- motion -----------------------------------------------------------------------------
    def motion(self, code: tuple[int, str, int] | None, values: dict[str, tuple[float, int]], line: int,
               words: list[tuple[str, str, int]]) -> None:
        st = self.state
        if code is not None:
            st.motion = None if code[0] == 800 else code[0]
        axes = [a for a in _AXES if a in values]
        is_arc = st.motion == 20 or st.motion == 30
        offsets = [o for o in _OFFSETS if o in values] if is_arc else []
        if not is_arc:
            for letter in "RIJK":
                if letter in values:
                    raise _BlockError(values[letter][1], f"{letter} is only used by arcs (G2/G3)")
            if "P" in values:
                raise _BlockError(values["P"][1], "P is only used by G4, G64 and arcs (G2/G3 turns)")
        if not axes and not (is_arc and offsets):
            return
        if st.motion is None:
            col = values[axes[0]][1] if axes else values[offsets[0]][1]
            raise _BlockError(col, "axis words without a motion mode (give G0, G1, G2 or G3)")
        motion_col = code[2] if code is not None else (values[axes[0]][1] if axes else words[0][2])
        programmed = st.position_m
        end = list(programmed)
        for a in axes:
            i = _AXIS_INDEX[a]
            v = values[a][0] * st.unit_m
            end[i] = v if st.absolute else programmed[i] + v
        rapid = st.motion == 0
        if rapid:
            feed_m_s = self.rapid_velocity_m_s
        else:
            if st.feed is None:
                raise _BlockError(motion_col, "feed move without F (give F in "
                                  f"{self.units_name()}/min before or in this block)")
            feed_m_s = st.feed * st.unit_m / 60.0
        if is_arc and st.arc_not_allowed:
            raise _BlockError(motion_col, "The move just after exiting cutter compensation mode must be straight, "
                              "not an arc")
        st.arc_not_allowed = False
        if rapid and st.laser_on:
            self.note(line, motion_col, "G0 with the laser on cuts at rapid speed")
        laser_on = st.laser_on or (self.every_feed_move_cuts and not rapid)
        if self.comp.active:
            move = Move(Line(np.zeros(3), np.zeros(3)), rapid, feed_m_s, laser_on, line, st.exact_stop,
                        st.blend_tolerance_m, st.power)  # its segment is set once compensation releases it
            self.comp.inch = st.unit_m == INCH_M
            try:
                if is_arc:
                    ci, cj, turn = self.arc_centre(programmed, end, values, motion_col)
                    self.comp.arc(turn > 0, (ci, cj), turn, end[0], end[1], end[2], (move, motion_col))
                else:
                    self.comp.straight(rapid, end[0], end[1], end[2], (move, motion_col))
            except KerfError as exc:
                raise _BlockError(motion_col, f"{exc} (kerf compensation)") from None
            st.position_m = end
            return
        start = self.tool_m
        segment: Segment
        if is_arc:
            ci, cj, turn = self.arc_centre(start, end, values, motion_col)
            segment = circle_arc(start, end, ci, cj, st.plane, turn)
        else:
            if math.dist(start, end) < ZERO_LENGTH_M:
                self.note(line, motion_col, "zero-length move dropped")
                st.position_m = end
                return
            segment = self.line_to(end)
        self.check_travel(segment, start, end, values, motion_col)
        self.emit(Move(segment, rapid, feed_m_s, laser_on, line, st.exact_stop, st.blend_tolerance_m, st.power), end)
        st.position_m = end

    def emit(self, move: Move, end: list[float]) -> None:
        """Release `move`, which ends at `end`: the next released move starts there."""
        self.out.append(move)
        self.n_moves += 1
        self.tool_m = end
        self.tool_array = move.segment.end if isinstance(move.segment, Line) else None

    def release(self, q: Queued) -> None:
        """A compensated move (or a dwell) that kerf compensation has let go: made into the program's."""
        if q.kind == "dwell":
            seconds, line, laser_on = q.payload
            self.out.append(Dwell(self.n_moves, seconds, line, laser_on))
            return
        move, col = q.payload
        start, end = self.tool_m, list(q.end)
        segment: Segment
        if q.kind == "arc":
            segment = circle_arc(start, end, q.centre[0], q.centre[1], 17, q.turn)
        else:
            if math.dist(start, end) < ZERO_LENGTH_M:
                self.note(move.line, col, "zero-length move dropped")
                return
            segment = self.line_to(end)
        outside = segment_outside_travel(segment, start, end, self.bounds)
        if outside is not None:
            raise _BlockError(col, f"{outside[2]} (kerf-compensated path)", move.line)
        self.emit(dataclasses.replace(move, segment=segment), end)

    def line_to(self, end: list[float]) -> Line:
        """The line from where the last released move ends to `end`; a line after a line starts with the end array
        of that line (not to be changed, as every segment)."""
        return Line(self.tool_array if self.tool_array is not None else np.array(self.tool_m), np.array(end))

    def cutter(self, code: tuple[int, str, int], values: dict[str, tuple[float, int]]) -> None:
        """G40 (off), G41/G42 D n (left/right, half of the kerf table's width n), G41.1/G42.1 D width."""
        st = self.state
        key, name, col = code
        if key == 400:
            was_compensating = self.comp.active and not self.comp.first_move
            try:
                self.comp.off()
            except KerfError as exc:
                raise _BlockError(col, f"{exc} (kerf compensation)") from None
            st.arc_not_allowed = st.arc_not_allowed or was_compensating
            return
        if st.plane != 17:
            raise _BlockError(col, f"{name} in the G{st.plane} plane is not supported: kerf compensation is in the "
                              "G17 (XY) plane (LinuxCNC also allows G18, for lathes)")
        d = values.pop("D", None)
        if key in (411, 421):
            if d is None:
                raise _BlockError(col, f"{name} with no D word (give the kerf width, e.g. D0.2)")
            radius_m = d[0] * st.unit_m / 2.0
        elif d is None:
            radius_m = 0.0
        else:
            n = round(d[0])
            if abs(d[0] - n) >= 1e-4:
                raise _BlockError(d[1], f"{name} requires D word to be a whole number (a kerf table entry)")
            if n < 0:
                raise _BlockError(d[1], "Negative D word tool radius index used")
            if n > len(self.kerf_widths_m):
                raise _BlockError(d[1], f"D{n}: requested tool {n} not found in the tool table (the config's "
                                  f"kerf.kerf_width_m has {len(self.kerf_widths_m)} entries)")
            radius_m = self.kerf_widths_m[n - 1] / 2.0 if n else 0.0
        try:
            self.comp.on(1 if key in (410, 411) else -1, radius_m, st.position_m)
        except KerfError as exc:
            raise _BlockError(col, str(exc)) from None

    def arc_centre(self, start: list[float], end: list[float], values: dict[str, tuple[float, int]],
                   col: int) -> tuple[float, float, int]:
        """Centre (first, second axis of the plane) and turn (see circle_arc) of the arc of this block."""
        st = self.state
        i, j, k = PLANE_AXES[st.plane]
        ccw = st.motion == 30
        oi, oj, ok = _OFFSETS[i], _OFFSETS[j], _OFFSETS[k]
        if ok in values and values[ok][0] != 0.0:
            raise _BlockError(values[ok][1], f"{ok} is not a centre offset in the G{st.plane} plane "
                              f"(use {oi} and {oj})")
        si, sj, ei, ej = start[i], start[j], end[i], end[j]
        chord = math.hypot(ei - si, ej - sj)
        if "R" in values:
            r_word, rcol = values["R"]
            if oi in values or oj in values:
                raise _BlockError(rcol, f"arc with both R and {oi}/{oj}: give one form")
            ci, cj = self.r_centre(si, sj, ei, ej, chord, r_word * st.unit_m, ccw, rcol)
        else:
            if st.arc_absolute and not (oi in values and oj in values):
                raise _BlockError(col, f"G90.1 arc needs both {oi} and {oj} (absolute centre)")
            di = values[oi][0] * st.unit_m if oi in values else 0.0
            dj = values[oj][0] * st.unit_m if oj in values else 0.0
            ci, cj = (di, dj) if st.arc_absolute else (si + di, sj + dj)
            r0 = math.hypot(si - ci, sj - cj)
            r1 = math.hypot(ei - ci, ej - cj)
            if r0 < ZERO_LENGTH_M:
                raise _BlockError(col, "arc radius is zero: the centre is at the start point")
            tol = max(ARC_TOLERANCE_M, ARC_TOLERANCE_REL * r0)
            if abs(r1 - r0) > tol:
                mm = 1e3
                raise _BlockError(col, f"arc end is not on the arc: radius {r0 * mm:.6g} mm at the start, "
                                  f"{r1 * mm:.6g} mm at the end (tolerance {tol * mm:.3g} mm)")
        turns = 1
        if "P" in values:
            p_turns, pcol = values["P"]
            if p_turns < 1 or p_turns != int(p_turns):
                raise _BlockError(pcol, f"P{p_turns:g}: arc turns must be a whole number >= 1")
            turns = int(p_turns)
        return ci, cj, turns if ccw else -turns

    def r_centre(self, si: float, sj: float, ei: float, ej: float, chord: float, r_m: float, ccw: bool,
                 col: int) -> tuple[float, float]:
        """Centre of the R-form arc: R > 0 the shorter arc (<= 180°), R < 0 the longer one."""
        if chord < ZERO_LENGTH_M:
            raise _BlockError(col, "R-form full circle (end = start): program full circles with I/J/K")
        radius = abs(r_m)
        half = 0.5 * chord
        if radius < half:
            if half - radius > max(ARC_TOLERANCE_M, ARC_TOLERANCE_REL * half):
                raise _BlockError(col, f"R{r_m / self.state.unit_m:g} is too small for the chord of "
                                  f"{chord / self.state.unit_m:.6g} {self.units_name()} (|R| must be >= chord/2)")
            radius = half
        # as LinuxCNC: within 1e-12 of a semicircle, a semicircle (not a centre 1e-10 m off the chord)
        d = 0.0 if half / radius > 1.0 - 1e-12 else math.sqrt(max(radius * radius - half * half, 0.0))
        ui, uj = (ei - si) / chord, (ej - sj) / chord
        side = (1.0 if ccw else -1.0) * (1.0 if r_m > 0 else -1.0)  # +1: centre left of the chord
        return 0.5 * (si + ei) - side * d * uj, 0.5 * (sj + ej) + side * d * ui

    def check_travel(self, segment: Segment, start: list[float], end: list[float],
                     values: dict[str, tuple[float, int]], col: int) -> None:
        """Refuse a move that leaves the travel; the column is the axis word's if it names the offending end,
        else the motion word's (an arc bulging out)."""
        outside = segment_outside_travel(segment, start, end, self.bounds)
        if outside is not None:
            n, value, message = outside
            axis = _AXES[n]
            raise _BlockError(values[axis][1] if axis in values and value == end[n] else col, message)


def segment_outside_travel(segment: Segment, start: list[float], end: list[float],
                           bounds: tuple[tuple[float, float], ...] | None) -> tuple[int, float, str] | None:
    """(axis index, value, message) of the first axis on which the segment from `start` to `end` leaves the
    travel, or None. Its extent (arc_extent for an arc) is only worked out when a box holding the segment is not
    inside the travel: both ends of a line; an arc's whole circle, widened by 1e-9·r, and both normal ends."""
    if bounds is None:
        return None
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = bounds
    if isinstance(segment, Arc):
        i, j, k = PLANE_AXES[segment.plane]
        r, c = segment.radius_m * (1.0 + 1e-9), segment.center
        lo, hi = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        lo[i], hi[i], lo[j], hi[j] = c[i] - r, c[i] + r, c[j] - r, c[j] + r
        lo[k], hi[k] = min(start[k], end[k]), max(start[k], end[k])
        if (xlo <= lo[0] and hi[0] <= xhi and ylo <= lo[1] and hi[1] <= yhi and zlo <= lo[2] and hi[2] <= zhi):
            return None
        return _outside_travel(arc_extent(segment, start, end), bounds)
    if (xlo <= start[0] <= xhi and xlo <= end[0] <= xhi and ylo <= start[1] <= yhi and ylo <= end[1] <= yhi
            and zlo <= start[2] <= zhi and zlo <= end[2] <= zhi):
        return None
    return _outside_travel([(min(a, b), max(a, b)) for a, b in zip(start, end)], bounds)


def _outside_travel(extent: list[tuple[float, float]],
                    bounds: tuple[tuple[float, float], ...]) -> tuple[int, float, str] | None:
    """(axis index, value, message) of the first axis whose (min, max) extent leaves the travel, or None."""
    for n in range(3):
        (lo, hi), (tlo, thi) = extent[n], bounds[n]
        if lo < tlo - 1e-12 or hi > thi + 1e-12:
            value = hi if hi > thi + 1e-12 else lo
            return n, value, (f"{_AXES[n]} = {value * 1e3:.6g} mm is outside the travel "
                              f"[{tlo * 1e3:g}, {thi * 1e3:g}] mm")
    return None


def circle_arc(start: list[float], end: list[float], ci: float, cj: float, plane: int, turn: int) -> Arc:
    """The circular (helical) arc from `start` to `end` about centre (ci, cj) in `plane`, as LinuxCNC's ARC_FEED
    gives it: `turn` > 0 counter-clockwise, < 0 clockwise, |turn| − 1 extra full turns; end = start is a full
    circle. The centre is moved onto the chord's perpendicular bisector (by at most the radius mismatch the
    caller allowed), so the arc is a circle that ends exactly at `end`; LinuxCNC runs a spiral there instead.
    """
    i, j, k = PLANE_AXES[plane]
    si, sj, ei, ej = start[i], start[j], end[i], end[j]
    chord = math.hypot(ei - si, ej - sj)
    if chord >= ZERO_LENGTH_M:
        ui, uj = (ei - si) / chord, (ej - sj) / chord
        mi, mj = 0.5 * (si + ei), 0.5 * (sj + ej)
        off = (ci - mi) * -uj + (cj - mj) * ui
        ci, cj = mi - uj * off, mj + ui * off
    radius = math.hypot(si - ci, sj - cj)
    a0 = math.atan2(sj - cj, si - ci)
    a1 = math.atan2(ej - cj, ei - ci)
    if chord < ZERO_LENGTH_M:
        sweep = TWO_PI
    else:
        sweep = (a1 - a0) % TWO_PI if turn > 0 else (a0 - a1) % TWO_PI
    sweep += TWO_PI * (abs(turn) - 1)
    centre = np.zeros(3)
    centre[i], centre[j], centre[k] = ci, cj, start[k]
    return Arc(centre, radius, a0, sweep if turn > 0 else -sweep, start[k], end[k], plane)


def arc_extent(arc: Arc, start: list[float], end: list[float]) -> list[tuple[float, float]]:
    """Per-axis (min, max) of an arc: its ends, plus the circle's extreme points inside the sweep."""
    out = [(min(a, b), max(a, b)) for a, b in zip(start, end)]
    i, j, _ = PLANE_AXES[arc.plane]
    a0, sw = arc.start_angle_rad, arc.sweep_rad
    lo, hi = min(a0, a0 + sw), max(a0, a0 + sw)
    if hi - lo >= TWO_PI:  # a full circle (or more turns) reaches every extreme
        lo, hi = 0.0, 1.5 * math.pi
    q = math.ceil(lo / (math.pi / 2))
    while q * math.pi / 2 <= hi:
        phi = q * math.pi / 2
        pi_ = arc.center[i] + arc.radius_m * math.cos(phi)
        pj = arc.center[j] + arc.radius_m * math.sin(phi)
        out[i] = (min(out[i][0], pi_), max(out[i][1], pi_))
        out[j] = (min(out[j][0], pj), max(out[j][1], pj))
        q += 1
    return out


# --- public entry points ------------------------------------------------------------------------


def program_of(name: str, text: str, items: Iterable[Move | Dwell], notes: Iterable[str], *,
               every_feed_move_cuts: bool) -> Program:
    """The Program of a program's moves and dwells in order (laser states as programmed; with
    `every_feed_move_cuts`, a program without M3/M4/M5, every feed move cuts)."""
    moves: list[Move] = []
    dwells: list[Dwell] = []
    for item in items:
        if isinstance(item, Move):
            moves.append(item)
        else:
            dwells.append(item)
    if every_feed_move_cuts:
        moves = [m if m.rapid or m.laser_on else dataclasses.replace(m, laser_on=True) for m in moves]
    return Program(name, text, tuple(moves), tuple(notes), tuple(dwells))


def check_program(text: str, name: str = "<program>", *, travel: Travel | None = None,
                  rapid_velocity_m_s: float = math.inf,
                  kerf_widths_m: tuple[float, ...] = ()) -> tuple[Program | None, list[ProgramError]]:
    """Parse `text`; return (program, []) or (None, every error found). `kerf_widths_m`: the D table."""
    parser = _Parser(name, travel, rapid_velocity_m_s, kerf_widths_m)
    program = parser.run(text)
    return program, parser.errors


def parse_program(text: str, name: str = "<program>", *, travel: Travel | None = None,
                  rapid_velocity_m_s: float = math.inf, kerf_widths_m: tuple[float, ...] = ()) -> Program:
    """Parse `text` into a Program; raise the first ProgramError.

    `rapid_velocity_m_s` becomes the feed_m_s of G0 moves (inf: the planner's rapid limit applies).
    """
    program, errors = check_program(text, name, travel=travel, rapid_velocity_m_s=rapid_velocity_m_s,
                                    kerf_widths_m=kerf_widths_m)
    if errors:
        raise errors[0]
    assert program is not None
    return program


def read_program_text(path: str | Path) -> str:
    path = Path(path)
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else "not a text file"
        raise ProgramError(f"{path}:0:0: cannot read program ({reason}); give the path of a G-code file") from None


def read_program_lines(path: str | Path) -> Iterator[str]:
    """The lines of a program file as str.splitlines() gives them, read in chunks (bounded memory); an unreadable
    file is a ProgramError."""
    path = Path(path)
    try:
        with path.open() as f:
            carry = ""
            while chunk := f.read(READ_CHUNK_CHARS):
                text = carry + chunk
                pieces = text.splitlines(keepends=True)
                last = pieces[-1]  # incomplete unless it ends in a line break that is not a '\r' before '\n'
                carry = last if last.endswith("\r") or last.splitlines()[0] == last else ""
                yield from text[:len(text) - len(carry)].splitlines()
            if carry:
                yield from carry.splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else "not a text file"
        raise ProgramError(f"{path}:0:0: cannot read program ({reason}); give the path of a G-code file") from None


def check_readable(path: str | Path) -> None:
    """Raise the ProgramError of a program file that cannot be read as text (read through in chunks)."""
    for _ in read_program_lines(path):
        pass


class ProgramReader:
    """A program read line by line: iterating gives its moves and dwells in program order as they are read
    (a Dwell's `before_move` counts the moves handed out before it), with bounded memory; nothing more once an
    error is found. After the iteration, `errors` holds every error (as check_program; LinuxCNC's interpreter:
    the one it stopped at) and `notes` the notes.

    The laser state of a move is the programmed one; a program without M3/M4/M5 cuts on every feed move, which
    only its end tells (`cuts_every_feed_move`), unless `every_feed_move_cuts` (known from an earlier pass)
    says so from the start. A file that cannot be read is one error, as for check_file. `interpreter`: one of
    INTERPRETERS (LinuxCNC's streams its moves while its processes run, trajectory_node.linuxcnc).
    """

    def __init__(self, source: str | Path, name: str | None = None, *, text: str | None = None,
                 travel: Travel | None = None, rapid_velocity_m_s: float = math.inf,
                 kerf_widths_m: tuple[float, ...] = (), every_feed_move_cuts: bool = False,
                 interpreter: str = "builtin") -> None:
        if interpreter not in INTERPRETERS:
            raise ValueError(f"interpreter {interpreter!r} is not one of {', '.join(INTERPRETERS)}")
        if interpreter != "builtin" and text is not None:
            raise ValueError(f"the {interpreter} interpreter reads program files, not text")
        self.name = name or str(source)
        self._source, self._text, self._interpreter = source, text, interpreter
        self._options = (travel, rapid_velocity_m_s, kerf_widths_m, every_feed_move_cuts)
        self._parser = _Parser(self.name, travel, rapid_velocity_m_s, kerf_widths_m, every_feed_move_cuts)
        self.errors: list[ProgramError] = self._parser.errors
        self.notes: list[str] = self._parser.notes
        self._saw_laser_call = False  # LinuxCNC's interpreter: a spindle call came

    def reread(self) -> ProgramReader:
        """A reader for another pass over the same program, laser states resolved from this (finished) pass."""
        travel, rapid_velocity_m_s, kerf_widths_m, _ = self._options
        return ProgramReader(self._source, self.name, text=self._text, travel=travel,
                             rapid_velocity_m_s=rapid_velocity_m_s, kerf_widths_m=kerf_widths_m,
                             every_feed_move_cuts=self.cuts_every_feed_move, interpreter=self._interpreter)

    @property
    def cuts_every_feed_move(self) -> bool:
        """No M3/M4/M5 in the program (read to its end): every feed move cuts (DESIGN §5)."""
        return not (self._parser.saw_laser_code or self._saw_laser_call)

    def __iter__(self) -> Iterator[Move | Dwell]:
        if self.errors:
            return
        try:
            if self._interpreter == "linuxcnc":
                yield from self._linuxcnc_items()
                return
            lines = self._text.splitlines() if self._text is not None else read_program_lines(self._source)
            yield from self._parser.items(lines)
        except ProgramError as exc:  # the file is not readable (further on) as text
            self.errors.append(exc)

    def _linuxcnc_items(self) -> Iterator[Move | Dwell]:
        from trajectory_node.linuxcnc import Reading, read_items

        travel, rapid_velocity_m_s, kerf_widths_m, every_feed_move_cuts = self._options
        reading = Reading(self.notes, self.errors)
        try:
            yield from read_items(self._source, self.name, reading, kerf_widths_m=kerf_widths_m, travel=travel,
                                  rapid_velocity_m_s=rapid_velocity_m_s, every_feed_move_cuts=every_feed_move_cuts)
        finally:
            self._saw_laser_call = reading.saw_laser


def program_items(program: Program) -> Iterator[Move | Dwell]:
    """A Program's moves and dwells in the order a ProgramReader gives them."""
    dwells = iter(program.dwells)
    dwell = next(dwells, None)
    for i, move in enumerate(program.moves):
        while dwell is not None and dwell.before_move <= i:
            yield dwell
            dwell = next(dwells, None)
        yield move
    while dwell is not None:
        yield dwell
        dwell = next(dwells, None)


INTERPRETERS = ("builtin", "linuxcnc")  # this parser (fast, embedded) | LinuxCNC's own (trajectory_node.linuxcnc)


def check_file(path: str | Path, name: str | None = None, *, travel: Travel | None = None,
               rapid_velocity_m_s: float = math.inf, kerf_widths_m: tuple[float, ...] = (),
               interpreter: str = "builtin") -> tuple[Program | None, list[ProgramError]]:
    """Read and interpret a program file with `interpreter`; (program, []) or (None, the errors found)."""
    if interpreter == "linuxcnc":
        from trajectory_node.linuxcnc import interpret

        return interpret(path, name, kerf_widths_m=kerf_widths_m, travel=travel,
                         rapid_velocity_m_s=rapid_velocity_m_s)
    if interpreter != "builtin":
        raise ValueError(f"interpreter {interpreter!r} is not one of {', '.join(INTERPRETERS)}")
    return check_program(read_program_text(path), name or str(path), travel=travel,
                         rapid_velocity_m_s=rapid_velocity_m_s, kerf_widths_m=kerf_widths_m)


def program_reader(path: str | Path, *, travel: Travel | None = None, rapid_velocity_m_s: float = math.inf,
                   kerf_widths_m: tuple[float, ...] = (), interpreter: str = "builtin",
                   every_feed_move_cuts: bool = False) -> ProgramReader:
    """A ProgramReader of a program file read by `interpreter`."""
    return ProgramReader(path, travel=travel, rapid_velocity_m_s=rapid_velocity_m_s, kerf_widths_m=kerf_widths_m,
                         every_feed_move_cuts=every_feed_move_cuts, interpreter=interpreter)


def load_program(path: str | Path, *, travel: Travel | None = None, rapid_velocity_m_s: float = math.inf,
                 kerf_widths_m: tuple[float, ...] = (), interpreter: str = "builtin") -> Program:
    """Read and interpret a program file; the first problem (an unreadable file too) is a ProgramError."""
    program, errors = check_file(path, travel=travel, rapid_velocity_m_s=rapid_velocity_m_s,
                                 kerf_widths_m=kerf_widths_m, interpreter=interpreter)
    if errors:
        raise errors[0]
    assert program is not None
    return program
