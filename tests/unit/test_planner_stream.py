"""Streamed reading and planning (long programs, bounded memory): sections give the numbers of the whole path."""

from __future__ import annotations

from dataclasses import astuple
from pathlib import Path

import numpy as np
import pytest

from hybridpos.bench.gcode_speed import sheet_program
from hybridpos.cli import main
from hybridpos.config import load_config
from hybridpos.programs import mousehole_gcode
from trajectory_node import gcode
from trajectory_node.gcode import ProgramReader, parse_program, program_items, read_program_lines
from trajectory_node.planner import PathStream, PlannedPath, plan_path, plan_sections
from trajectory_node.section import path_points
from trajectory_node.stream import setpoint_segment, setpoint_segments

LIMITS = load_config().path_limits


def _zigzag(n: int) -> str:
    """A G64-blended zig-zag with dwells, feed changes and tangent arcs: long chains of many runs."""
    lines = ["G21 G90 G17 G64 P0.05 F12000", "M3"]
    x = -1400.0
    for k in range(n):
        x += 3.0 + (k % 5)
        lines.append(f"G1 X{x:.3f} Y{(k % 2) * 4.0:.3f}" + (f" F{6000 + 3000 * (k % 4)}" if k % 7 == 0 else ""))
        if k % 11 == 0:
            lines.append(f"G3 X{x + 2:.3f} Y{(k % 2) * 4.0 + 2:.3f} R2")
            x += 2.0
            lines.append(f"G1 X{x:.3f} Y{(k % 2) * 4.0 + 4:.3f}")
        if k % 37 == 36:
            lines.append("G4 P0.01")
    return "\n".join(lines + ["M5", "G4 P0.02", "M2"]) + "\n"


PROGRAMS = {"zigzag": _zigzag(400), "sheet": sheet_program(600), "mousehole": mousehole_gcode(21.0)}


def _same(a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...]) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b))


@pytest.mark.parametrize("name", PROGRAMS)
@pytest.mark.parametrize("batch, settle", [(1, 2), (5, 3), (64, 16)])
def test_sections_of_any_size_give_the_numbers_of_the_whole_path(name: str, batch: int, settle: int) -> None:
    program = parse_program(PROGRAMS[name], f"{name}.ngc")
    whole = PlannedPath(program, list(plan_sections(program_items(program), LIMITS, batch_segments=10**9)))
    sections = list(plan_sections(program_items(program), LIMITS, batch_segments=batch, settle_segments=settle))
    streamed = PlannedPath(program, sections)
    assert np.array_equal(whole._rows, streamed._rows)
    assert np.array_equal(whole.table.s0, streamed.table.s0)
    assert [astuple(r) for r in whole.feed_reductions] == [astuple(r) for r in streamed.feed_reductions]
    t = np.linspace(-0.01, whole.duration_s + 0.01, 2001)
    assert _same(whole.sample(t), streamed.sample(t))
    for cap in (10**9, 57):  # /trajectory/path of the node (sections) and of the batch bag (the whole path)
        viewed = path_points(sections, 1e-3, cap)
        assert np.array_equal(viewed, path_points([whole], 1e-3, cap)) and len(viewed) <= cap + 1
    stream = PathStream(plan_sections(program_items(program), LIMITS, batch_segments=batch, settle_segments=settle))
    for t0 in t[::10].tolist():
        pair = np.array([t0, t0 + 1e-3])
        assert _same(whole.sample(pair), stream.sample(pair))
        assert whole.status_at(t0) == stream.status_at(t0)
    assert stream.status_at(whole.duration_s).done


def test_a_long_blended_chain_is_cut_at_settled_boundaries() -> None:
    """Sections that start at speed: the planner did not wait for the chain's end (bounded look-ahead)."""
    program = parse_program(PROGRAMS["zigzag"], "zigzag.ngc")
    sections = list(plan_sections(program_items(program), LIMITS, batch_segments=8, settle_segments=8))
    entering_at_speed = [s for s in sections if s._rows[0, 2] > 0.0]
    assert len(entering_at_speed) > 10
    assert max(len(s.table.length) for s in sections) < len(plan_path(program, LIMITS).table.length) / 10


def test_program_reader_gives_the_moves_of_parse_program(tmp_path: Path) -> None:
    text = PROGRAMS["zigzag"].replace("M3\n", "").replace("M5\n", "")  # no laser code: every feed move cuts
    (tmp_path / "z.ngc").write_text(text)
    program = parse_program(text, str(tmp_path / "z.ngc"))
    first = ProgramReader(tmp_path / "z.ngc")
    items = list(first)
    assert first.errors == [] and first.cuts_every_feed_move
    assert [m.laser_on for m in items if isinstance(m, gcode.Move)] == [False] * len(program.moves)
    def row(item: gcode.Move | gcode.Dwell) -> tuple:
        if isinstance(item, gcode.Dwell):
            return astuple(item)
        ends = item.segment.point(np.array([0.0, 0.5e-3])).ravel()
        return (item.rapid, item.feed_m_s, item.laser_on, item.line, *ends)

    again = list(first.reread())  # the second pass knows the laser rule
    assert [row(i) for i in again] == [row(i) for i in program_items(program)]


@pytest.mark.parametrize("text", ["a\r\nb\rc\n\nd", "x\r\n" * 7, "p\x0bq\u2028r\x85s\r", "no newline", "\r\n\r\n"])
def test_lines_are_read_in_chunks_as_splitlines_gives_them(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                           text: str) -> None:
    path = tmp_path / "p.ngc"
    path.write_bytes(text.encode())
    for chunk in (1, 2, 3, 1 << 20):
        monkeypatch.setattr(gcode, "READ_CHUNK_CHARS", chunk)
        assert list(read_program_lines(path)) == text.splitlines()


def test_check_counts_as_the_program_does(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = PROGRAMS["zigzag"].replace("M3\n", "")  # M5 only: a laser code, so nothing cuts
    for name, body in (("cuts.ngc", PROGRAMS["zigzag"]), ("off.ngc", text)):
        (tmp_path / name).write_text(body)
        program = parse_program(body, name)
        assert main(["check", str(tmp_path / name)]) == 0
        out = capsys.readouterr().out
        cutting = sum(m.laser_on for m in program.moves)
        assert f"({cutting} cutting, {sum(m.rapid for m in program.moves)} rapid)" in out
        assert f"cutting length    {program.cutting_length_m * 1e3:.3f} mm" in out
        assert f"duration          {plan_path(program, LIMITS).duration_s:.4f} s" in out


@pytest.mark.parametrize("name", PROGRAMS)
def test_the_batch_engines_setpoints_in_one_call_are_the_nodes_cycle_by_cycle(name: str) -> None:
    """stream.setpoint_segments (one compiled call for the run) gives setpoint_segment's numbers bit for bit, and
    the compiled scalar sampling agrees with the vectorised numpy one to rounding."""
    path = plan_path(parse_program(PROGRAMS[name], f"{name}.ngc"), LIMITS)
    n = int(path.duration_s * 1000) + 20
    samples, segments = setpoint_segments(path, n, 1_000_000)
    for k in range(0, n, 7):
        one = setpoint_segment(path, k, 1_000_000)
        assert segments[k].t0_ns == one.t0_ns and segments[k].duration_s == one.duration_s
        assert all(np.array_equal(x, y) for x, y in zip(astuple(segments[k].start) + astuple(segments[k].end),
                                                        astuple(one.start) + astuple(one.end)))
    t = np.arange(n + 1) * 1e-3
    for compiled, vectorised in zip(path.sample(t, small=True), path.sample(t, small=False)):
        np.testing.assert_allclose(compiled, vectorised, rtol=1e-12, atol=1e-12)
    assert samples.shape == (n + 1, 3, 3)
