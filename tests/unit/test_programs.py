"""The paper's programs: geometry of the generators, the shipped files, the `program` and `check` commands."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from hybridpos.cli import main
from hybridpos.config import PROGRAM_DIR
from hybridpos.geometry import Arc, Line, end_point, junction_angle_rad, start_point
from hybridpos.programs import corner_gcode, mousehole_gcode, shipped_programs
from trajectory_node.gcode import parse_program


def test_shipped_programs_equal_the_generator_output() -> None:
    for name, text in shipped_programs().items():
        assert (PROGRAM_DIR / name).read_text() == text, f"regenerate {name} with `hybridpos program`"


@pytest.mark.parametrize("at_mm", [(0.0, 0.0), (300.0, -700.0)])
def test_mousehole_is_the_papers_figure_11(at_mm: tuple[float, float]) -> None:
    prog = parse_program(mousehole_gcode(21.0, at_mm))
    off = np.array([*at_mm, 0.0]) * 1e-3
    rapid, edge1, fillet1, notch, fillet2, edge2 = (m.segment for m in prog.moves)
    assert prog.moves[0].rapid and [m.laser_on for m in prog.moves] == [False] + [True] * 5
    np.testing.assert_array_equal(start_point(rapid), [0, 0, 0])
    assert isinstance(edge1, Line) and isinstance(edge2, Line)
    np.testing.assert_allclose(edge1.start - off, [-0.080, 0, 0], atol=1e-12)
    np.testing.assert_allclose(end_point(edge2) - off, [0.080, 0, 0], atol=1e-12)
    for arc, centre_mm, radius_mm in ((fillet1, (-25.456, -9), 9), (notch, (0, 0), 18), (fillet2, (25.456, -9), 9)):
        assert isinstance(arc, Arc)
        np.testing.assert_allclose(arc.center[:2] - off[:2], np.array(centre_mm) * 1e-3, atol=0.5e-6)
        assert arc.radius_m == pytest.approx(radius_mm * 1e-3, abs=2e-9)
    assert notch.point(np.array(notch.length / 2))[1] - off[1] == pytest.approx(-0.018, abs=1e-9)  # toward −y
    cut = [m.segment for m in prog.moves[1:]]
    for a, b in itertools.pairwise(cut):
        np.testing.assert_allclose(end_point(a), start_point(b), atol=1e-12)
        assert junction_angle_rad(a, b) < 1e-6  # tangent, well inside the planner's 1e-4 rad
    assert prog.moves[1].feed_m_s == pytest.approx(0.35, rel=1e-12)


@pytest.mark.parametrize("radius_mm", [2.0, 18.0])
def test_corner_runs_along_x_then_a_tangent_arc_then_along_y(radius_mm: float) -> None:
    prog = parse_program(corner_gcode(radius_mm, 50.0, (100.0, 200.0)))
    _, leg1, arc, leg2 = (m.segment for m in prog.moves)
    r = radius_mm * 1e-3
    np.testing.assert_allclose(leg1.start, [0.0, 0.2, 0], atol=1e-12)
    np.testing.assert_allclose(end_point(leg2), [0.1, 0.3, 0], atol=1e-12)
    assert isinstance(arc, Arc) and arc.radius_m == pytest.approx(r, abs=1e-12)
    assert arc.sweep_rad == pytest.approx(math.pi / 2, abs=1e-9)
    assert junction_angle_rad(leg1, arc) < 1e-9 and junction_angle_rad(arc, leg2) < 1e-9
    assert prog.moves[1].feed_m_s == pytest.approx(50 / 60, rel=1e-12)


def test_corner_radius_must_fit_the_legs() -> None:
    with pytest.raises(ValueError, match="must be > 0 and < the leg length"):
        corner_gcode(150.0)


def test_program_command_writes_the_file_and_check_summarises_it(tmp_path, capsys) -> None:
    out = tmp_path / "c.ngc"
    assert main(["program", "corner", "--radius-mm", "5", "--at-mm", "10,20", "-o", str(out)]) == 0
    assert out.read_text() == corner_gcode(5.0, 21.0, (10.0, 20.0))
    assert main(["check", str(out)]) == 0
    summary = capsys.readouterr().out
    assert "ok" in summary and "moves             4 (3 cutting, 1 rapid)" in summary
    assert "feed reductions   0" in summary


def test_program_command_refuses_a_placement_outside_the_travel(capsys) -> None:
    assert main(["program", "mousehole", "--at-mm", "1450,0"]) == 2
    assert "outside the travel" in capsys.readouterr().err


def test_check_command_prints_every_error_and_exits_2(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.ngc"
    bad.write_text("G1 X1\nG5 X2\nG1 X1 F100\n")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:1:1: feed move without F" in err and f"{bad}:2:1: G5 is not supported" in err
    assert main(["check", str(tmp_path / "missing.ngc")]) == 2
    assert "cannot read program" in capsys.readouterr().err
