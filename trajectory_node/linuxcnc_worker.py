"""Runs inside Debian's python3.11 with an unpacked LinuxCNC on PYTHONPATH/LD_LIBRARY_PATH (see
trajectory_node.linuxcnc_tree): interprets programs with LinuxCNC's `gcode` module and streams every canonical call
as one text line, doubles written with repr (exact). Standard library only; not imported by hybridpos.

    python3.11 linuxcnc_worker.py TOOL_TABLE VAR_FILE UNIT_CODE RS274      (then one request per stdin line)

A request is `<TAB>path` (the module alone) or `rs274<TAB>path`: then the standalone RS274 (the same interpreter,
its canonical calls printed with 4 decimals) reads the program beside the module, in its own HOME, and is followed
move by move for what the module does not report: the spindle calls (M3/M4 = laser on, M5 = off; with cutter
compensation the interpreter holds a move back, so only the call order tells which moves an M5 follows), S, and
the path-control tolerance of G64 P. Its coordinates must match the module's to its 4 decimals, move by move, or
the two are out of step.
Tool table: LinuxCNC's format, "T<n> P<n> D<diameter in inch>" per line, tool n in pocket n (the interpreter
looks a D number up in the tool database loaded from this file and reads that index from `get_tool`). The
parameter file VAR_FILE is emptied before each program, so every program starts from the same parameters.
Records (positions in inch and feeds in inch/min, as the module gives them; `line` the program line):
  M units spindle cutter path          modal codes ×10 (G21 -> 210, M5 -> 5, G40 -> 400, G61 -> 610), when one
                                       changes at a new line
  T line x y z | F line x y z          STRAIGHT_TRAVERSE | STRAIGHT_FEED
  A line end1 end2 centre1 centre2 turn end3   ARC_FEED in the current plane (first, second axis; normal axis)
  R feed | P plane | D line seconds    SET_FEED_RATE, SELECT_PLANE (1 XY, 2 YZ, 3 XZ), DWELL
  O line | X line                      a tool-length offset applied | a move of an axis other than X Y Z
  G x y z | Q x y z | W degrees        work offset (G54..G59.3, G10 L2), G92 offset, XY rotation (G10 R): the
                                       canonical moves are in program coordinates, these place them on the machine
  S laser power tolerance              following rs274, before the move it applies to, when it changes: the
                                       spindle (1 on, 0 off, - no call yet), S (- none), G64 P in m (- none)
  K message                            following rs274, before a move rs274 does not give (then no more S or K):
                                       the call it gives instead that we cannot follow, or nothing (out of step)
  E code line message                  end of the program: code 1-3 = ended (M2/M30, end of file), else an error
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile

import gcode  # type: ignore[import-not-found]  # LinuxCNC's module, from the unpacked tree

_MM_PER_INCH = 25.4
INCH_M, MM_M = 25.4e-3, 1e-3
RS274_TOLERANCE = 6e-5  # rs274 prints %.4f: half a unit of the last digit, plus float noise
RS274_CHUNK_BYTES = 1 << 20
_RS274_CALL = re.compile(rb"^ *\d+ N\S* +([A-Z_0-9]+)\(([^,)\n]*)(?:, ([^,)\n]*))?", re.MULTILINE)
_RS274_MOTIONS = frozenset((b"STRAIGHT_TRAVERSE", b"STRAIGHT_FEED", b"ARC_FEED"))
_RS274_REFUSED = {
    b"NURBS_FEED": "splines (G5, G5.1, G5.2) are not supported: LinuxCNC's gcode module gives them as line segments",
    b"START_SPEED_FEED_SYNCH": "spindle-synchronized motion (G33, G33.1, G76) is not supported on a laser",
    b"RIGID_TAP": "rigid tapping (G33.1) is not supported on a laser",
    b"STRAIGHT_PROBE": "probing (G38.x) is not supported",
}
_OUT_OF_STEP = ""


def _tools(path: str) -> dict[int, float]:
    tools = {}
    with open(path) as f:
        for line in f:
            words = {w[0]: w[1:] for w in line.split()}
            if "T" in words:
                tools[int(words["T"])] = float(words.get("D", "0"))
    return tools


class _Rs274:
    """The standalone rs274 reading the same program: its motion calls one by one, with the state they run under
    (spindle, S, G64 P, units, as its calls before them set it)."""

    def __init__(self, rs274: str, tool_table: str, program: str) -> None:
        self.home = tempfile.mkdtemp(prefix="rs274-", dir=os.getcwd())  # its own HOME: its own tool table mmap
        self.proc = subprocess.Popen([rs274, "-t", tool_table, "-v", os.path.join(self.home, "rs274.var"), "-g",
                                      program], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, env=dict(os.environ, HOME=self.home), cwd=self.home,
                                     bufsize=0)
        self.laser_on = None  # None: no spindle call yet
        self.power = None
        self.tolerance_m = None
        self.unit_m = MM_M
        self.moves = self._moves()

    def _moves(self):
        """(first, second number printed) of each motion call; (nan, nan, the reason) for a call we cannot follow,
        last. The output is read in chunks and its calls picked out by one regular expression per chunk."""
        carry = b""
        while True:
            chunk = os.read(self.proc.stdout.fileno(), RS274_CHUNK_BYTES)
            text = carry + chunk if chunk else carry + b"\n"
            cut = text.rfind(b"\n") + 1
            text, carry = text[:cut], text[cut:]
            for name, first, second in _RS274_CALL.findall(text):  # "   12 N..... NAME(first, second, ..."
                if name in _RS274_MOTIONS:
                    yield float(first), float(second), None
                elif name in _RS274_REFUSED:
                    yield math.nan, math.nan, _RS274_REFUSED[name]
                    return
                elif name.startswith(b"START_SPINDLE"):
                    self.laser_on = True
                elif name == b"STOP_SPINDLE_TURNING":
                    self.laser_on = False if self.laser_on is not None else None
                elif name == b"SET_SPINDLE_SPEED":  # (spindle, speed)
                    self.power = float(second)
                elif name == b"USE_LENGTH_UNITS":
                    self.unit_m = INCH_M if b"INCHES" in first else MM_M
                elif name == b"SET_MOTION_CONTROL_MODE":  # (CANON_CONTINUOUS, 0.010000) or (CANON_EXACT_PATH)
                    tol = float(second) if second and first == b"CANON_CONTINUOUS" else 0.0
                    self.tolerance_m = tol * self.unit_m if tol > 0.0 else None
            if not chunk:
                return

    def close(self) -> None:
        self.moves.close()
        self.proc.stdout.close()
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        shutil.rmtree(self.home, ignore_errors=True)


class _Canon:
    """The callbacks `gcode.parse` calls (AXIS's canon interface); each writes its record."""

    def __init__(self, out, tools: dict[int, float], var_file: str, rs274: _Rs274 | None) -> None:
        self.write = out.write
        self.tools = tools
        self.parameter_file = var_file
        self.line = 0
        self.modal = ""
        self.rs274 = rs274
        self.state = (None, None, None)  # the last S record's

    def _follow(self, first: float, second: float) -> None:
        """rs274's next move, before the module's (first and second number of its canonical call, in inch): an S
        record if its state changed, or the K record and no more following when it is not this move."""
        rs274 = self.rs274
        if rs274 is None:
            return
        printed_first, printed_second, refused = next(rs274.moves, (math.nan, math.nan, _OUT_OF_STEP))
        unit_m = rs274.unit_m
        if refused is None and not (
                abs(printed_first - first * INCH_M / unit_m) <= RS274_TOLERANCE * max(1.0, abs(printed_first))
                and abs(printed_second - second * INCH_M / unit_m) <= RS274_TOLERANCE * max(1.0, abs(printed_second))):
            refused = _OUT_OF_STEP
        if refused is not None:
            self.write(f"K {refused}\n")
            self.rs274 = None
            return
        state = (rs274.laser_on, rs274.power, rs274.tolerance_m)
        if state != self.state:
            self.state = laser_on, power, tolerance_m = state
            self.write(f"S {'-' if laser_on is None else int(laser_on)} {'-' if power is None else repr(power)} "
                       f"{'-' if tolerance_m is None else repr(tolerance_m)}\n")

    def next_line(self, state) -> None:
        self.line = state.sequence_number
        modal = f"M {state.units} {state.spindle} {state.cutter_side} {state.path_mode}\n"
        if modal != self.modal:
            self.modal = modal
            self.write(modal)

    def _extra(self, a, b, c, u, v, w) -> None:
        if a or b or c or u or v or w:
            self.write(f"X {self.line}\n")

    def straight_traverse(self, x, y, z, a, b, c, u, v, w) -> None:
        self._follow(x, y)
        self.write(f"T {self.line} {x!r} {y!r} {z!r}\n")
        self._extra(a, b, c, u, v, w)

    def straight_feed(self, x, y, z, a, b, c, u, v, w) -> None:
        self._follow(x, y)
        self.write(f"F {self.line} {x!r} {y!r} {z!r}\n")
        self._extra(a, b, c, u, v, w)

    def arc_feed(self, end1, end2, centre1, centre2, turn, end3, a, b, c, u, v, w) -> None:
        self._follow(end1, end2)
        self.write(f"A {self.line} {end1!r} {end2!r} {centre1!r} {centre2!r} {turn} {end3!r}\n")
        self._extra(a, b, c, u, v, w)

    def straight_probe(self, *args) -> None:
        self.write(f"X {self.line}\n")

    rigid_tap = straight_probe

    def set_feed_rate(self, feed) -> None:
        self.write(f"R {feed!r}\n")

    def set_plane(self, plane) -> None:
        self.write(f"P {plane}\n")

    def dwell(self, seconds) -> None:
        self.write(f"D {self.line} {seconds!r}\n")

    def tool_offset(self, *offsets) -> None:
        self.write(f"O {self.line}\n")

    def set_g5x_offset(self, index, x, y, z, *rest) -> None:
        self.write(f"G {x!r} {y!r} {z!r}\n")

    def set_g92_offset(self, x, y, z, *rest) -> None:
        self.write(f"Q {x!r} {y!r} {z!r}\n")

    def set_xy_rotation(self, degrees) -> None:
        self.write(f"W {degrees!r}\n")

    def get_tool(self, pocket):
        diameter = self.tools.get(pocket, 0.0)
        return (pocket if pocket in self.tools else -1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                diameter, 0.0, 0.0, 0)

    def get_external_length_units(self) -> float:
        return 1.0 / _MM_PER_INCH  # machine units: mm

    def get_external_angular_units(self) -> float:
        return 1.0

    def get_axis_mask(self) -> int:
        return 7  # X Y Z

    def get_block_delete(self) -> bool:
        return False

    def check_abort(self) -> bool:
        return False

    def __getattr__(self, name):  # comments, messages, offsets, rotation: nothing to record
        return _ignore


def _ignore(*args) -> None:
    return None


def main() -> int:
    tool_table, var_file, unit_code, rs274_path = sys.argv[1:5]
    tooldata = ctypes.CDLL("libtooldata.so.0")
    # C++ symbols: tool_mmap_creator(EMC_TOOL_STAT const*, int), tooldata_load(char const*, char**)
    tooldata._Z17tool_mmap_creatorPK13EMC_TOOL_STATi(None, 0)
    tooldata._Z13tooldata_loadPKcPPc(tool_table.encode(), None)
    tools = _tools(tool_table)
    out = sys.stdout
    for request in sys.stdin:
        follow, _, program = request.rstrip("\n").partition("\t")
        open(var_file, "w").close()
        rs274 = _Rs274(rs274_path, tool_table, program) if follow == "rs274" else None  # started first: both run
        try:
            canon = _Canon(out, tools, var_file, rs274)
            try:
                # parse's own line is off by one for errors found while reading a block; the module announces the
                # line the interpreter stopped on with a last next_line call, so that line is the canon's
                code, _ = gcode.parse(program, canon, unit_code, "")
                message = gcode.strerror(code) if code > gcode.MIN_ERROR else ""
            except Exception as exc:  # a callback failed: report it as the program's error
                code, message = gcode.MAX_ERROR, f"{type(exc).__name__}: {exc}"
        finally:  # also when the reader has gone (a broken pipe): rs274 ends with this program
            if rs274 is not None:
                rs274.close()
        line = canon.line
        out.write(f"E {code} {line} {' '.join(message.split())}\n")
        out.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
