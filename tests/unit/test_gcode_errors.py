"""Every class of G-code error: PROGRAM:LINE:COL: message, never a traceback; check_program reports all."""

from __future__ import annotations

import re

import pytest

from hybridpos.config import load_config
from hybridpos.errors import ProgramError
from trajectory_node.gcode import check_program, parse_program

ERRORS = [
    ("G1 X1 E5 F100", "1:7: unknown word E"),
    ("G21\nG1 X1e9 F100", "2:4: X1e9: exponent notation is not RS274/NGC; write X as a decimal number (X1000000000)"),
    ("G1 x-2.5E-3 F100", "1:4: x-2.5E-3: exponent notation is not RS274/NGC; write X as a decimal number (X-0.0025)"),
    ("G0 X1\n\ufeffG0 X2", "2:1: a byte-order mark (U+FEFF) is only allowed at the very start of the program"),
    ("G0 X1\ufeff Y2", "1:6: a byte-order mark (U+FEFF) is only allowed at the very start"),
    ("G12 X1", "1:1: unknown code G12"),
    ("G0 X0\nM123", "2:1: unknown code M123"),
    ("G0 G1 X1 F100", "1:4: G1 and G0 are in the same modal group (motion); give only one per block"),
    ("G20 G21 G0 X1", "1:5: G21 and G20 are in the same modal group (units)"),
    ("M3 M5 G0 X1", "1:4: M5 and M3 are in the same modal group (laser)"),
    ("G0 X1\nG1 X10", "2:1: feed move without F (give F in mm/min before or in this block)"),
    ("G1 X10 F0", "1:8: F0 must be > 0 (feed in mm/min)"),
    ("G1 X10 F-5", "1:8: F-5 must be > 0"),
    ("G1 Xinf F100", "1:4: X has a non-finite number"),
    ("G1 X" + "9" * 400 + " F100", "1:4: X999999999999... is not a finite number"),
    ("G0 X2000", "1:4: X = 2000 mm is outside the travel [-1500, 1500] mm"),
    ("G0 X1490\nG2 X1490 Y-24 I0 J-12 F100", "2:1: X = 1502 mm is outside"),  # the arc bulges past +x
    ("G2 X10 Y0 I4 J0 F100", ("1:1: arc end is not on the arc: radius 4 mm at the start, 6 mm at the end "
                              "(tolerance 0.002 mm)")),
    ("G2 X0 Y0 R5 F100", "1:10: R-form full circle (end = start): program full circles with I/J/K"),
    ("G2 X10 Y0 R2 F100", "1:11: R2 is too small for the chord of 10 mm (|R| must be >= chord/2)"),
    ("G2 X1 Y1 F100", "1:1: arc radius is zero: the centre is at the start point"),
    ("G17 G2 X0 Y0 I5 K2 F100", "1:17: K is not a centre offset in the G17 plane (use I and J)"),
    ("G2 X10 R5 I5 F100", "1:8: arc with both R and I/J: give one form"),
    ("G90.1 G2 X10 I5 F100", "1:7: G90.1 arc needs both I and J (absolute centre)"),
    ("G0 X1 (comment", "1:7: unclosed comment: '(' without ')' on this line"),
    ("G21 G90\nM2", "1:1: program without motion: no G0, G1, G2 or G3 move"),
    ("", "1:1: program without motion"),
    ("G1 X[1+2] F100", "1:5: expressions in [ ] are not supported"),
    ("#1=5", "1:1: # parameters are not supported"),
    ("o100 sub", "1:1: O-words (subroutines, loops, conditionals) are not supported"),
    ("G81 X1 Y1 Z-1 R1", "1:1: G81 is not supported: canned cycles"),
    ("G43 H1", "1:1: G43 is not supported: tool-length offsets"),
    ("G41 D1", "1:5: D1: requested tool 1 not found in the tool table (the config's kerf.kerf_width_m has 0"),
    ("G18 G41.1 D1", "1:5: G41.1 in the G18 plane is not supported"),
    ("G1 X1 D1 F100", "1:7: D word with no G41, G42, G41.1 or G42.1 to use it"),
    ("G92 X0", "1:1: G92 is not supported: coordinate offsets"),
    ("G55 G0 X1", "1:1: G55 is not supported: work coordinate systems other than G54"),
    ("M98 P100", "1:1: M98 is not supported: subroutine calls"),
    ("G1 A10 F100", "1:4: rotary axes (A) are not supported"),
    ("/G0 X1", "1:1: block-delete lines (/) are not supported"),
    ("G1 X1 X2 F100", "1:7: word X appears twice in one block"),
    ("G1 X F100", "1:4: word X has no number (write e.g. X10.5)"),
    ("G1 X1 F100 $", "1:12: unexpected character '$'"),
    ("G0 X1 %", "1:7: '%' is only allowed alone on a line"),
    ("X10", "1:1: axis words without a motion mode (give G0, G1, G2 or G3)"),
    ("G0 X1\nG80\nX2", "3:1: axis words without a motion mode"),
    ("G4", "1:1: G4 needs P (dwell time in seconds)"),
    ("G4 P-1", "1:4: G4 P-1: dwell time must be >= 0 s"),
    ("G64 P-1 G0 X1", "1:5: G64 P-1: blend tolerance must be >= 0"),
    ("G1 X1 I1 F100", "1:7: I is only used by arcs (G2/G3)"),
    ("G1 X1 R1 F100", "1:7: R is only used by arcs (G2/G3)"),
    ("G1 X1 P1 F100", "1:7: P is only used by G4, G64 and arcs"),
    ("G2 X0 Y0 I1 J0 P1.5 F100", "1:16: P1.5: arc turns must be a whole number >= 1"),
]


@pytest.mark.parametrize("text, expected", ERRORS, ids=[e[1][:40] for e in ERRORS])
def test_error_names_program_line_column_and_what_is_wrong(text: str, expected: str) -> None:
    with pytest.raises(ProgramError, match="^" + re.escape(f"prog.ngc:{expected}")):
        parse_program(text, "prog.ngc", travel=load_config().travel)


def test_check_program_reports_every_error_in_line_order() -> None:
    text = "G0 X1\nG1 X2\nG1 X3 F0\nG2 X4 Q1\nG0 X5"
    program, errors = check_program(text, "p.ngc")
    assert program is None
    assert [str(e).split(": ")[0] for e in errors] == ["p.ngc:2:1", "p.ngc:3:7", "p.ngc:4:7"]


def test_valid_program_has_no_errors() -> None:
    program, errors = check_program("G0 X1\nG1 X2 F100", "p.ngc")
    assert errors == [] and program is not None and len(program.moves) == 2
