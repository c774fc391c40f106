"""Kerf compensation (G41/G42 D, G41.1/G42.1) in our parser: the offset path, and the impossible cases
answered with the line (LinuxCNC's rules; the oracle tier compares the paths with LinuxCNC's own)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from hybridpos.errors import ProgramError
from hybridpos.geometry import Arc, Line
from trajectory_node.gcode import parse_program

KERF = (0.0002, 0.0003)
SQUARE = ("G21 F1000\nG0 X-5 Y-5\nM3\n{comp}\nG1 X0 Y0\nG1 X10 Y0\nG1 X10 Y10\nG1 X0 Y10\nG1 X0 Y0\nG40\n"
          "G1 X-5 Y-5\nM5\n")


def _corners_mm(text: str) -> list[tuple[float, float]]:
    program = parse_program(text, "square.ngc", kerf_widths_m=KERF)
    return [tuple(np.round(m.segment.end[:2] * 1e3, 9)) for m in program.moves
            if m.line in (6, 7, 8, 9) and isinstance(m.segment, Line)]


def test_g41_d1_offsets_a_square_by_half_the_kerf_inside() -> None:
    assert _corners_mm(SQUARE.format(comp="G41 D1")) == [(9.9, 0.1), (9.9, 9.9), (0.1, 9.9), (0.1, 0.0)]


def test_g42_offsets_outside_with_corner_arcs_of_the_kerf_radius() -> None:
    program = parse_program(SQUARE.format(comp="G42.1 D0.3"), "square.ngc")
    arcs = [m.segment for m in program.moves if isinstance(m.segment, Arc)]
    assert len(arcs) == 3 and all(a.radius_m == pytest.approx(0.00015, abs=1e-15) for a in arcs)
    ends = [tuple(np.round(m.segment.end[:2] * 1e3, 9)) for m in program.moves if isinstance(m.segment, Line)]
    assert {(10.0, -0.15), (10.15, 10.0), (0.0, 10.15)} <= set(ends)


def test_no_d_or_d0_compensates_nothing() -> None:
    plain = parse_program(SQUARE.format(comp="G40"), "square.ngc")
    for comp in ("G41", "G41 D0"):
        program = parse_program(SQUARE.format(comp=comp), "square.ngc", kerf_widths_m=KERF)
        assert [m.segment.end.tolist() for m in program.moves] == [m.segment.end.tolist() for m in plain.moves]


@pytest.mark.parametrize("text, expected", [
    ("G21 F100\nG41.1 D2\nG1 X0.5 Y0\nM2", "prog.ngc:3:1: Length of cutter compensation entry move is not greater "
                                           "than the tool radius (kerf radius 1 mm)"),
    ("G21 F100\nG0 X-5\nG41.1 D2\nG1 X0 Y0\nG1 X10\nG1 X10.5 Y-10\nG1 X10.6 Y0\nG40\nM2",
     "prog.ngc:7:1: Straight feed in concave corner cannot be reached by the tool without gouging"),
    ("G21 F100\nG0 X-5 Y5\nG41.1 D2\nG1 X0 Y5\nG3 X0 Y5.6 I0 J0.3\nM2",
     "prog.ngc:5:1: Tool radius not less than arc radius with comp (arc radius 0.3 mm, kerf radius 1 mm)"),
    # a tie: arc radius = kerf radius in exact arithmetic (R0.5 with D1 as diameter), found against LinuxCNC
    ("G21 G17 G90 F500\nG0 X0 Y-1\nG42.1 D1\nG1 X0 Y0\nG2 X-0.2081 Y0.4546 R0.5\nG40\nG1 X0 Y0\nM2",
     "prog.ngc:5:1: Tool radius not less than arc radius with comp (arc radius 0.5 mm, kerf radius 0.5 mm)"),
    ("G21 F100\nG41 D3\nG1 X5\nM2", "prog.ngc:2:5: D3: requested tool 3 not found"),
    ("G21 F100\nG41 D1\nG1 X5\nG41 D1\nM2", "prog.ngc:4:1: Cannot turn cutter radius comp on when on"),
    ("G21 F100\nG41 D1\nG1 X5\nG18\nM2", "prog.ngc:4:1: Cannot change planes with cutter radius compensation on"),
    ("G21 F100\nG41 D1\nG1 X5\nG1 Y5\nG40\nG2 X0 Y0 I-2 J-2\nM2",
     "prog.ngc:6:1: The move just after exiting cutter compensation mode must be straight, not an arc"),
])
def test_impossible_compensation_names_the_line(text: str, expected: str) -> None:
    with pytest.raises(ProgramError, match="^" + expected.replace("(", r"\(").replace(")", r"\)")):
        parse_program(text, "prog.ngc", kerf_widths_m=KERF)


def test_check_answers_exit_2_naming_the_line_of_a_corner_tighter_than_the_kerf(tmp_path: object) -> None:
    program = tmp_path / "tight.ngc"  # type: ignore[operator]
    program.write_text("G21 F100\nG0 X-5\nG41.1 D2\nG1 X0 Y0\nG1 X10\nG1 X10.5 Y-10\nG1 X10.6 Y0\nG40\nM2\n")
    done = subprocess.run([sys.executable, "-m", "hybridpos.cli", "check", str(program)], capture_output=True,
                          text=True)
    assert done.returncode == 2
    expected = f"{program}:7:1: Straight feed in concave corner cannot be reached by the tool without gouging"
    assert expected in done.stderr
