"""`--interpreter linuxcnc`: programs read through LinuxCNC's interpreter as a stream (trajectory_node.linuxcnc), the
same moves as the whole-program read, our parser's geometry where both read a program, LinuxCNC's laser order
under kerf compensation, and its errors as PROGRAM:LINE:1: message with exit 2."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import psutil
import pytest

from hybridpos.bench.gcode_speed import sheet_program
from hybridpos.cli import main
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.geometry import Arc, Line
from trajectory_node.gcode import Dwell, Move, check_file, parse_program, program_items, program_reader
from trajectory_node.linuxcnc import Reading, interpret, read_items
from trajectory_node.linuxcnc_tree import LinuxCncTree
from trajectory_node.planner import plan_sections

CONFIG = load_config()
KERF = CONFIG.kerf.kerf_width_m
LASER_AND_BLEND = ("G21 G90 F600\nG64 P0.05\nS200 M3\nG1 X10\nG1 Y10\nG4 P0.5\nG61\nG1 X0\nM5\nS350 M3 G1 Y0\n"
                   "M5\nM2\n")
KERF_M5 = ("G21 G90 F1000\nG0 X-5 Y-5\nS500 M3\nG41 D1\nG1 X0 Y0\nG1 X10 Y0\nM5\nG1 X10 Y10\nM3\nG1 X0 Y10\n"
           "G1 X0 Y0\nG40\nG1 X-5 Y-5\nM5\nM2\n")


@pytest.fixture(autouse=True)
def _tree(linuxcnc_tree: LinuxCncTree) -> None:
    """The tier's LinuxCNC (skipped with the reason when it is not available)."""


def _write(tmp_path: Path, text: str, name: str = "prog.ngc") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _geometry(item: Move | Dwell) -> tuple[object, ...]:
    if isinstance(item, Dwell):
        return ("dwell", item.before_move, item.duration_s, item.line, item.laser_on)
    seg = item.segment
    shape = ((*seg.start, *seg.end) if isinstance(seg, Line) else
             (*seg.center, seg.radius_m, seg.start_angle_rad, seg.sweep_rad, seg.normal_start_m, seg.normal_end_m))
    return (type(seg).__name__, item.rapid, item.feed_m_s, item.laser_on, item.line, item.exact_stop,
            item.blend_tolerance_m, item.power, *shape)


@pytest.mark.parametrize("text", [LASER_AND_BLEND, KERF_M5, sheet_program(3000)], ids=["blend", "kerf", "sheet"])
def test_the_stream_gives_the_moves_of_the_whole_program_read(tmp_path: Path, text: str) -> None:
    path = _write(tmp_path, text)
    program, errors = interpret(path, kerf_widths_m=KERF, travel=CONFIG.travel)
    assert errors == [] and program is not None
    reader = program_reader(path, travel=CONFIG.travel, kerf_widths_m=KERF, interpreter="linuxcnc")
    assert [_geometry(i) for i in reader] == [_geometry(i) for i in program_items(program)]
    assert reader.errors == [] and reader.notes == list(program.notes) and not reader.cuts_every_feed_move


def test_spindle_s_and_g64_p_come_from_rs274_in_call_order(tmp_path: Path) -> None:
    program = interpret(_write(tmp_path, LASER_AND_BLEND))[0]
    assert program is not None
    moves = [(m.line, m.laser_on, m.power, m.blend_tolerance_m) for m in program.moves]
    assert moves == [(4, True, 200.0, 5e-5), (5, True, 200.0, 5e-5), (8, True, 200.0, None),
                     (10, True, 350.0, None)]  # line 10: S and M3 run before the move of their block
    assert [(d.before_move, d.duration_s, d.line) for d in program.dwells] == [(2, 0.5, 6)]


def test_laser_states_under_kerf_compensation_follow_rs274s_call_order(tmp_path: Path) -> None:
    """With G41 the interpreter holds a move back until it has read the next one; rs274 prints where the spindle
    calls fall among the moves it issues (here M5 on line 7 flushes line 6's moves, which still cut)."""
    program = interpret(_write(tmp_path, KERF_M5), kerf_widths_m=KERF)[0]
    assert program is not None
    laser = {m.line: m.laser_on for m in program.moves}
    assert laser == {2: False, 5: True, 6: True, 8: False, 10: True, 11: True, 13: True}


@pytest.mark.parametrize("name", ["mousehole.ngc", "corner_r5.ngc"])
def test_a_repository_program_has_our_parsers_geometry(name: str) -> None:
    path = PROGRAM_DIR / name
    ours = parse_program(path.read_text(), name, travel=CONFIG.travel)
    theirs, errors = check_file(path, name, travel=CONFIG.travel, interpreter="linuxcnc")
    assert errors == [] and theirs is not None and len(theirs.moves) == len(ours.moves)
    for mine, other in zip(ours.moves, theirs.moves):
        assert (mine.line, mine.rapid, mine.laser_on, type(mine.segment)) == \
               (other.line, other.rapid, other.laser_on, type(other.segment))
        if isinstance(mine.segment, Arc):
            assert np.allclose(mine.segment.center, other.segment.center, rtol=0.0, atol=1e-9)
        for s in (0.0, mine.segment.length):
            assert np.allclose(mine.segment.point(np.array(s)), other.segment.point(np.array(s)), rtol=0.0, atol=1e-9)


def test_a_program_without_m3_cuts_every_feed_move_on_the_second_pass(tmp_path: Path) -> None:
    path = _write(tmp_path, "G21 F600\nG0 X1\nG1 X5\nG2 X7 Y0 I1 J0\nM2\n")
    first = program_reader(path, interpreter="linuxcnc")
    assert [m.laser_on for m in first if isinstance(m, Move)] == [False, False, False]
    assert first.cuts_every_feed_move
    assert [m.laser_on for m in first.reread() if isinstance(m, Move)] == [False, True, True]
    program = interpret(path)[0]
    assert program is not None and [m.laser_on for m in program.moves] == [False, True, True]


@pytest.mark.parametrize(("text", "where", "message"), [
    ("G21 F100\nG1 X1\nG1 X2 Q3\nM2\n", ":3:1: ", "(LinuxCNC)"),
    ("G21\nG1 X3\nM2\n", ":2:1: ", "zero feed rate"),
    ("G21 F100\nG1 X2\nG1 X5000\nM2\n", ":3:1: ", "outside the travel"),
    ("G21 F100\nG5 X1 Y1 I0 J1 P1 Q0\nM2\n", ":2:1: ", "splines (G5, G5.1, G5.2) are not supported"),
])
def test_check_reports_linuxcncs_error_with_its_line_and_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                                                 text: str, where: str, message: str) -> None:
    path = _write(tmp_path, text, "bad.ngc")
    assert main(["check", str(path), "--interpreter", "linuxcnc"]) == 2
    err = capsys.readouterr().err
    assert f"{path}{where}" in err and message in err and "Traceback" not in err


def test_check_reads_what_our_parser_refuses(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = _write(tmp_path, "G21 F100\n#1=3\nG1 X[#1*2] Y#1\nO100 sub\nG1 X1\nO100 endsub\nO100 call\nG43 H1\nG1 X0\n"
                            "M2\n")
    assert main(["check", str(path), "--interpreter", "linuxcnc", "--notes"]) == 0
    out = capsys.readouterr().out
    assert "ok (linuxcnc interpreter)" in out and "moves             3" in out and "G43 tool-length offset" in out


def test_moves_rs274_does_not_give_stop_the_read_at_that_move(tmp_path: Path,
                                                                 linuxcnc_tree: LinuxCncTree) -> None:
    """The worker follows rs274 move by move: where rs274 prints another move than the module gives (here an rs274
    whose X2 reads X2.5), the read stops at that move's line with the out-of-step error, before its own checks."""
    fake = tmp_path / "rs274"
    fake.write_text(f"#!/bin/sh\n'{linuxcnc_tree.rs274}' \"$@\" | sed -e 's/FEED(2.0000/FEED(2.5000/'\n")
    fake.chmod(0o755)

    class Rewritten(LinuxCncTree):
        @property
        def rs274(self) -> Path:
            return fake

    tree = Rewritten(linuxcnc_tree.root)
    for text, n_moves in (("G21 F100\nG1 X1\nG1 X2\nG1 X3\nM2\n", 1), ("G21 F100\nG1 X1\nG1 X2 Y5000\nM2\n", 1),
                          ("G21 F100\nG1 X1\nG1 X1.5\nM2\n", 2)):
        reading = Reading([], [])
        items = list(read_items(_write(tmp_path, text), "p.ngc", reading, travel=CONFIG.travel, tree=tree))
        assert len(items) == n_moves
        assert [str(e) for e in reading.errors] == ([] if n_moves == 2 else [
            "p.ngc:3:1: rs274 and LinuxCNC's gcode module give different moves here (tool changes and other "
            "machine-specific steps differ between them): the LinuxCNC front end cannot follow this program; try "
            "--interpreter builtin"])


def test_a_read_stopped_early_ends_both_processes(tmp_path: Path) -> None:
    before = set(psutil.Process().children(recursive=True))  # the tier's session worker may be running
    reader = iter(program_reader(_write(tmp_path, sheet_program(20_000)), interpreter="linuxcnc"))
    assert isinstance(next(reader), Move)
    assert len(set(psutil.Process().children(recursive=True)) - before) == 2  # the gcode-module worker and rs274
    reader.close()  # type: ignore[attr-defined]  # a generator: closing it closes LinuxCNC's processes
    assert set(psutil.Process().children(recursive=True)) == before


def test_the_streamed_read_holds_memory_bounded(tmp_path: Path) -> None:
    """Four times the program, the same peak memory within 20 % (past the planner's settled stretch; measured:
    14.1 MB at 30 000 and at 100 000 lines, where the whole-program read grows with the program)."""
    peaks = []
    for lines in (15_000, 60_000):
        path = _write(tmp_path, sheet_program(lines), f"sheet{lines}.ngc")
        tracemalloc.start()
        try:
            reader = program_reader(path, travel=CONFIG.travel, interpreter="linuxcnc")
            for _ in plan_sections(reader, CONFIG.path_limits):
                pass
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
        assert reader.errors == []
    assert peaks[1] < 1.2 * peaks[0]
