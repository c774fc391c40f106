"""Runs inside Debian's python3.11 with an unpacked LinuxCNC on PYTHONPATH/LD_LIBRARY_PATH (see
trajectory_node.linuxcnc_tree): interprets programs with LinuxCNC's `gcode` module and streams every canonical call
as one text line, doubles written with repr (exact). Standard library only; not imported by hybridpos.

    python3.11 linuxcnc_worker.py TOOL_TABLE VAR_FILE UNIT_CODE      (then one program path per stdin line)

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
  E code line message                  end of the program: code 1-3 = ended (M2/M30, end of file), else an error
"""

from __future__ import annotations

import ctypes
import sys

import gcode  # type: ignore[import-not-found]  # LinuxCNC's module, from the unpacked tree

_MM_PER_INCH = 25.4


def _tools(path: str) -> dict[int, float]:
    tools = {}
    with open(path) as f:
        for line in f:
            words = {w[0]: w[1:] for w in line.split()}
            if "T" in words:
                tools[int(words["T"])] = float(words.get("D", "0"))
    return tools


class _Canon:
    """The callbacks `gcode.parse` calls (AXIS's canon interface); each writes its record."""

    def __init__(self, out, tools: dict[int, float], var_file: str) -> None:
        self.write = out.write
        self.tools = tools
        self.parameter_file = var_file
        self.line = 0
        self.modal = ""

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
        self.write(f"T {self.line} {x!r} {y!r} {z!r}\n")
        self._extra(a, b, c, u, v, w)

    def straight_feed(self, x, y, z, a, b, c, u, v, w) -> None:
        self.write(f"F {self.line} {x!r} {y!r} {z!r}\n")
        self._extra(a, b, c, u, v, w)

    def arc_feed(self, end1, end2, centre1, centre2, turn, end3, a, b, c, u, v, w) -> None:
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
    tool_table, var_file, unit_code = sys.argv[1:4]
    tooldata = ctypes.CDLL("libtooldata.so.0")
    # C++ symbols: tool_mmap_creator(EMC_TOOL_STAT const*, int), tooldata_load(char const*, char**)
    tooldata._Z17tool_mmap_creatorPK13EMC_TOOL_STATi(None, 0)
    tooldata._Z13tooldata_loadPKcPPc(tool_table.encode(), None)
    tools = _tools(tool_table)
    out = sys.stdout
    for request in sys.stdin:
        program = request.rstrip("\n")
        open(var_file, "w").close()
        canon = _Canon(out, tools, var_file)
        try:
            # parse's own line is off by one for errors found while reading a block; the module announces the
            # line the interpreter stopped on with a last next_line call, so that line is the canon's
            code, _ = gcode.parse(program, canon, unit_code, "")
            message = gcode.strerror(code) if code > gcode.MIN_ERROR else ""
        except Exception as exc:  # a callback failed: report it as the program's error
            code, message = gcode.MAX_ERROR, f"{type(exc).__name__}: {exc}"
        line = canon.line
        out.write(f"E {code} {line} {' '.join(message.split())}\n")
        out.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
