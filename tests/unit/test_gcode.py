"""G-code parser: the supported subset as exact geometry, modal state, notes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridpos.config import load_config
from hybridpos.errors import ProgramError
from hybridpos.geometry import Arc, Line, end_point, junction_angle_rad, start_point
from trajectory_node.gcode import Move, ProgramReader, load_program, parse_program

MOUSEHOLE = """G21 G90 G17
G0 X-80 Y0
M3
G1 X-25.455844 F21000
G2 X-16.970563 Y-6 I0 J-9
G3 X16.970563 Y-6 I16.970563 J6
G2 X25.455844 Y0 I8.485281 J-3
G1 X80
M5
M2
"""


def test_paper_subset_parses_to_exact_geometry() -> None:
    prog = parse_program(MOUSEHOLE, "mh.ngc", travel=load_config().travel)
    kinds = [type(m.segment).__name__ for m in prog.moves]
    assert kinds == ["Line", "Line", "Arc", "Arc", "Arc", "Line"]
    np.testing.assert_allclose(start_point(prog.moves[0].segment), [0, 0, 0], atol=0)
    assert prog.moves[0].rapid and not prog.moves[0].laser_on
    assert all(m.laser_on and m.feed_m_s == pytest.approx(0.35, rel=1e-12) for m in prog.moves[1:])
    radii = [m.segment.radius_m for m in prog.moves[2:5]]
    np.testing.assert_allclose(radii, [9e-3, 18e-3, 9e-3], atol=2e-9)
    assert [np.sign(m.segment.sweep_rad) for m in prog.moves[2:5]] == [-1, 1, -1]
    for a, b in zip(prog.moves[1:], prog.moves[2:]):
        np.testing.assert_allclose(end_point(a.segment), start_point(b.segment), atol=1e-12)
        assert junction_angle_rad(a.segment, b.segment) < 1e-6
    assert [m.line for m in prog.moves] == [2, 4, 5, 6, 7, 8]
    assert len(prog.cutting_segments()) == 5
    assert prog.cutting_length_m == pytest.approx(sum(m.segment.length for m in prog.moves[1:]), rel=1e-12)


def test_words_are_case_insensitive_and_spaces_optional() -> None:
    a = parse_program("g0x10y-5z1\ng1x0f600")
    b = parse_program("G0 X 10 Y -5 Z 1\nG01 X0 F600")
    for ma, mb in zip(a.moves, b.moves):
        np.testing.assert_array_equal(ma.segment.end, mb.segment.end)
    np.testing.assert_allclose(a.moves[0].segment.end, [0.010, -0.005, 0.001], atol=0)
    assert a.moves[1].feed_m_s == pytest.approx(0.01)


def test_comments_line_numbers_and_percent_markers_are_skipped() -> None:
    text = "%\n(header comment)\nN10 G0 X1 (move) Y2 ; trailing\nN20 G1 X3 F100 ;(not a paren comment\n%\nG0 X99\n"
    prog = parse_program(text, "c.ngc")
    assert len(prog.moves) == 2
    np.testing.assert_allclose(prog.moves[1].segment.end, [0.003, 0.002, 0], atol=1e-15)
    assert any("after the program end" in n for n in prog.notes)


@pytest.mark.parametrize("encoding", ["utf-8-sig", "utf-8"])
def test_a_byte_order_mark_at_the_start_is_accepted(tmp_path, encoding: str) -> None:
    """Editors saving 'UTF-8 with BOM' write U+FEFF first; LinuxCNC calls it a bad character, we skip it."""
    path = tmp_path / "bom.ngc"
    path.write_text("%\nG21 G0 X1\n%\n", encoding=encoding)
    program = load_program(path)
    assert [m.line for m in program.moves] == [2]
    assert [m.line for m in ProgramReader(path) if isinstance(m, Move)] == [2]  # read as a stream too
    bom_first = parse_program("\ufeffG21 G0 X1 (c)", "p.ngc")
    assert [m.line for m in bom_first.moves] == [1]


def test_incremental_distance_and_inch_units() -> None:
    prog = parse_program("G20 G91\nG1 X1 Y1 F10\nX1\nG90 G21 X0 Y0")
    ends = [m.segment.end for m in prog.moves]
    np.testing.assert_allclose(ends, [[0.0254, 0.0254, 0], [0.0508, 0.0254, 0], [0, 0, 0]], atol=1e-15)
    assert prog.moves[0].feed_m_s == pytest.approx(10 * 0.0254 / 60, rel=1e-12)
    assert prog.moves[2].feed_m_s == pytest.approx(10 * 0.001 / 60, rel=1e-12)  # F keeps its number: now mm/min


@pytest.mark.parametrize("block, centre_mm, sweep_deg", [
    ("G2 X20 Y0 I10 J0", (10, 0), -180.0),
    ("G3 X20 Y0 R10", (10, 0), 180.0),                   # R > 0, G3 from (10,... ) see start below
    ("G2 X10 Y10 R10", (10, 0), -90.0),
    ("G2 X10 Y10 R-10", (0, 10), -270.0),
    ("G3 X10 Y10 R10", (0, 10), 90.0),
    ("G90.1 G2 X10 Y10 I10 J0", (10, 0), -90.0),
    ("G2 X0 Y0 I10 J0", (10, 0), -360.0),               # full circle
    ("G2 X0 Y0 I10 J0 P3", (10, 0), -1080.0),           # three turns
])
def test_arc_forms_give_centre_and_sweep(block: str, centre_mm: tuple[float, float], sweep_deg: float) -> None:
    prog = parse_program(f"G1 F100 X0 Y0\n{block}")
    arc = prog.moves[-1].segment
    assert isinstance(arc, Arc)
    np.testing.assert_allclose(arc.center[:2], np.array(centre_mm) * 1e-3, atol=1e-12)
    assert math.degrees(arc.sweep_rad) == pytest.approx(sweep_deg, abs=1e-9)


def test_arc_in_other_planes_and_helix() -> None:
    prog = parse_program("G1 F100 X10 Y0 Z0\nG18 G2 X0 Z10 I-10 K0\nG19 G3 Y10 Z0 J0 K-10\nG17 G3 X-10 Y0 Z5 I0 J-10")
    for m in prog.moves[1:]:
        np.testing.assert_allclose(end_point(m.segment), m.segment.point(np.array(m.segment.length)), atol=0)
    zx, yz, helix = (m.segment for m in prog.moves[1:])
    assert zx.plane == 18 and yz.plane == 19
    np.testing.assert_allclose(end_point(zx), [0, 0, 0.010], atol=1e-15)
    np.testing.assert_allclose(end_point(yz), [0, 0.010, 0], atol=1e-15)
    np.testing.assert_allclose(end_point(helix), [-0.010, 0, 0.005], atol=1e-15)
    assert helix.length == pytest.approx(math.hypot(math.pi / 2 * 0.010, 0.005), rel=1e-12)


def test_arc_centre_is_moved_onto_the_bisector_so_the_arc_ends_at_the_programmed_point() -> None:
    prog = parse_program("G1 F100 X0 Y0\nG2 X10.0015 Y0 I5 J0")  # end radius 1.5 µm off, within tolerance
    np.testing.assert_allclose(end_point(prog.moves[-1].segment), [0.0100015, 0, 0], atol=1e-15)


def test_program_without_laser_codes_cuts_on_every_feed_move() -> None:
    prog = parse_program("G0 X1\nG1 X2 F100\nG2 X4 I1 J0")
    assert [m.laser_on for m in prog.moves] == [False, True, True]


def test_m3_m5_in_a_motion_block_act_before_the_move() -> None:
    prog = parse_program("G1 X1 F100\nG1 X2 M3 S500\nG1 X3\nG1 X4 M5\nG1 X5 M4")
    assert [m.laser_on for m in prog.moves] == [False, True, True, False, True]
    assert prog.moves[1].power == 500.0


def test_zero_length_move_is_dropped_with_a_note() -> None:
    prog = parse_program("G1 X1 F100\nG1 X1\nG1 X2", "z.ngc")
    assert len(prog.moves) == 2
    assert prog.notes == ("z.ngc:2:1: zero-length move dropped",)


def test_harmless_cam_codes_are_ignored_with_a_note() -> None:
    prog = parse_program("G40 G49 G54 G80 G94 G98 T1 M6 M8\nG0 X1\nM9", "cam.ngc")
    assert len(prog.moves) == 1
    for code in ("G49", "G54", "G80", "G94", "G98", "T ", "M6", "M8", "M9"):  # G40 is kerf compensation off
        assert any(code in n for n in prog.notes), code
    assert all(n.startswith("cam.ngc:") for n in prog.notes)


def test_dwell_and_path_control_modes() -> None:
    prog = parse_program("G1 X1 F100\nG4 P0.5\nG61.1 X2\nG64 P0.01 X3\nG61 X4\nG4 P1")
    stops = [(m.exact_stop, m.blend_tolerance_m) for m in prog.moves]
    assert stops == [(False, None), (True, None), (False, pytest.approx(1e-5)), (False, None)]
    assert [(d.before_move, d.duration_s, d.line) for d in prog.dwells] == [(1, 0.5, 2), (4, 1.0, 6)]


def test_first_move_starts_at_the_machine_start() -> None:
    prog = parse_program("G0 X5 Y5 Z5")
    assert isinstance(prog.moves[0].segment, Line)
    np.testing.assert_array_equal(prog.moves[0].segment.start, [0, 0, 0])


def test_unreadable_file_is_a_program_error_naming_it(tmp_path) -> None:
    missing = tmp_path / "nope.ngc"
    with pytest.raises(ProgramError, match=r"nope\.ngc:0:0: cannot read program"):
        load_program(missing)
    binary = tmp_path / "bin.ngc"
    binary.write_bytes(b"\xff\xfe\x00G0")
    with pytest.raises(ProgramError, match=r"bin\.ngc:0:0: cannot read program \(not a text file\)"):
        load_program(binary)
