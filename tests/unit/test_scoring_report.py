"""Rendering a score (Markdown, JSON, terminal table) and the `hybridpos score` command, on synthetic runs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from hybridpos import cli
from hybridpos.commands import score as score_command
from hybridpos.config import DEFAULT_CONFIG
from hybridpos.geometry import end_point, start_point
from hybridpos.recording import Recording
from hybridpos.report import render_json, render_markdown, render_table, report_paths
from hybridpos.scoring import Score
from tests.unit.scoring_synth import (
    CONTOUR,
    UM,
    Chain,
    contour_chain,
    dwell,
    move,
    offset_normal,
    recording,
    score,
)
from trajectory_node.gcode import parse_program

TWO_CUTS = """(two cuts with a rapid between)
G21 G90 G17
G0 X0 Y0
M3
G1 X20 Y0 F6000
M5
G0 X20 Y30
M3
G1 X0 Y30
M5
M2
"""
RAPID_M_S = 0.5


def offset_score() -> Score:
    chain = contour_chain(lead_cycles=0)
    return score(recording(chain, actual=offset_normal(37 * UM), true=offset_normal(1234 * UM)), CONTOUR)


def test_markdown_gives_errors_in_micrometres_and_lists_every_segment() -> None:
    md = render_markdown(offset_score())
    assert "| actual (/tcp/actual) | 37.00 | " in md
    assert "| structure, uncompensated (/machine/tcp_true) | 1234.00 | " in md
    assert "| 1 | – | arc | 8.000 | 5.093 | 6.000 |" in md  # index, line, kind, mm, mm, m/min
    assert "## Definitions" in md


def test_json_is_the_score_in_si_units() -> None:
    s = offset_score()
    data = json.loads(render_json(s))
    assert data["contour"]["max_m"] == pytest.approx(37e-6, abs=1e-12)
    assert data == json.loads(json.dumps(s.to_dict()))


def test_terminal_table_is_compact() -> None:
    table = render_table(offset_score())
    rows = table.splitlines()
    assert len(rows) == 9 and max(len(r) for r in rows) <= 120
    assert rows[0] == "outcome completed"
    assert rows[3].split()[-3:] == ["37.00", "37.00", "37.00"]
    assert rows[7].startswith("path lag    max ")


def two_cuts_recording() -> Recording:
    """The TWO_CUTS program run exactly (cuts at F, rapid at 0.5 m/s), TCP offset 25 µm during the cuts."""
    program = parse_program(TWO_CUTS, "two_cuts.ngc")
    moves = program.moves
    chain = Chain([dwell(start_point(moves[0].segment), 5),
                   *[move(m.segment, RAPID_M_S if m.rapid else m.feed_m_s) for m in moves],
                   dwell(end_point(moves[-1].segment), 5)])
    rec = recording(chain, actual=offset_normal(25 * UM))
    return Recording(**{**rec.__dict__, "program_name": program.name, "program_text": TWO_CUTS,
                        "config_yaml": DEFAULT_CONFIG.read_text()})


def test_score_command_writes_markdown_and_json_next_to_the_bag(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "run.mcap"
    monkeypatch.setattr(score_command, "load_recording", lambda path: two_cuts_recording())
    assert cli.main(["score", str(bag), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    md, js = report_paths(bag)
    assert (md.name, js.name) == ("run.score.md", "run.score.json")
    assert json.loads(js.read_text()) == printed
    assert "Score: two_cuts.ngc" in md.read_text()
    assert printed["contour"]["max_m"] == pytest.approx(25e-6, abs=1e-9)
    assert [s["line"] for s in printed["segments"]] == [5, 9]
    assert [s["feed_m_s"] for s in printed["segments"]] == pytest.approx([0.1, 0.1])
    assert printed["scanner"]["field_half_width_m"] == pytest.approx([0.02, 0.02, 0.005])
    assert math.isclose(printed["speed"]["mean_m_s"], 0.1, rel_tol=1e-9)


def test_score_command_prints_the_table(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(score_command, "load_recording", lambda path: two_cuts_recording())
    assert cli.main(["score", str(tmp_path / "run.mcap")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("outcome completed\nscore  two_cuts.ngc") and "run.score.json" in out


def test_score_command_refuses_a_missing_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["score", str(tmp_path / "missing.mcap")]) == 2
    assert "missing.mcap" in capsys.readouterr().err


def test_score_command_refuses_a_bag_without_program(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    rec = two_cuts_recording()
    monkeypatch.setattr(score_command, "load_recording",
                        lambda path: Recording(**{**rec.__dict__, "program_text": ""}))
    assert cli.main(["score", str(tmp_path / "run.mcap")]) == 2
    assert "no program attached" in capsys.readouterr().err
