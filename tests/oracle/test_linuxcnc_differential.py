"""Differential test: our parser against LinuxCNC's own interpreter (tests/oracle/differential.py says what
agreement means) on every program of the repository, every program of the G-code tests, and generated
programs: G0/G1/G2/G3 with IJ and R, G90/G91, G20/G21, G17/G18/G19, helices, full circles and P turns,
lowercase, no spaces, N numbers, and blocks both must refuse. Hypothesis is derandomized (same programs in
every run)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybridpos.bench.gcode_speed import sheet_program
from hybridpos.config import PROGRAM_DIR
from hybridpos.geometry import Line
from hybridpos.programs import shipped_programs
from tests.oracle.differential import compare
from tests.unit.test_gcode import MOUSEHOLE
from tests.unit.test_gcode_errors import ERRORS
from trajectory_node.gcode import check_program
from trajectory_node.linuxcnc import LinuxCnc

GENERATED_PROGRAMS = 2000
KERF_PROGRAMS = 600
KERF_WIDTHS_M = (0.0002, 0.0003, 0.0005)  # the reference machine's table
MM = 1.0
INCH = 25.4
# plane -> (first, second, normal) axis letters and (first, second) centre-offset letters
PLANES = {17: ("XYZ", "IJ"), 18: ("ZXY", "KI"), 19: ("YZX", "JK")}
AXIS = {"X": 0, "Y": 1, "Z": 2}


def _repository_programs() -> list[tuple[str, str]]:
    files = [(p.name, p.read_text()) for p in sorted(PROGRAM_DIR.glob("*.ngc"))]
    return files + sorted(shipped_programs().items()) + [("sheet_2000.ngc", sheet_program(2000))]


def _test_programs() -> list[tuple[str, str]]:
    return [("test_gcode MOUSEHOLE", MOUSEHOLE)] + [(f"test_gcode_errors {expected[:30]}", text)
                                                    for text, expected in ERRORS]


@pytest.mark.parametrize("name, text", _repository_programs(), ids=lambda v: v if len(v) < 40 else None)
def test_repository_programs_agree_with_linuxcnc(linuxcnc: LinuxCnc, name: str, text: str) -> None:
    assert compare(text, name, linuxcnc, KERF_WIDTHS_M) is None


def test_a_program_starting_with_a_byte_order_mark_agrees_with_linuxcnc_reading_it_without(linuxcnc: LinuxCnc) -> None:
    assert compare("\ufeff" + MOUSEHOLE, "bom.ngc", linuxcnc, KERF_WIDTHS_M) is None


def test_every_test_program_agrees_with_linuxcnc(linuxcnc: LinuxCnc) -> None:
    disagreements = [(name, why) for name, text in _test_programs()
                     if (why := compare(text, "prog.ngc", linuxcnc, KERF_WIDTHS_M)) is not None]
    assert disagreements == []


# --- generated programs ---------------------------------------------------------------------------


def _fmt(value_mm: float, unit: float) -> float:
    """The number written for a length in program units (4 decimals in mm, 5 in inch)."""
    return round(value_mm / unit, 4 if unit == MM else 5)


class _Writer:
    """Tracks the position (mm, as the parsers compute it from the written numbers) while blocks are drawn."""

    def __init__(self, draw: st.DrawFn) -> None:
        self.draw = draw
        self.pos = [0.0, 0.0, 0.0]
        self.unit, self.absolute, self.plane = MM, True, 17
        self.lines: list[str] = []
        self.lower = draw(st.booleans())
        self.sep = draw(st.sampled_from([" ", "", "  "]))
        self.numbered = draw(st.booleans())

    def block(self, *words: str) -> None:
        text = self.sep.join(w for w in words if w)
        if self.numbered:
            text = f"N{len(self.lines) * 10 + 10}{self.sep}{text}"
        self.lines.append(text.lower() if self.lower else text)

    def axis_word(self, axis: str, target_mm: float) -> str:
        """The word moving `axis` to about target_mm; updates the tracked position to what it really means."""
        i = AXIS[axis]
        if self.absolute:
            value = _fmt(target_mm, self.unit)
            self.pos[i] = value * self.unit
        else:
            value = _fmt(target_mm - self.pos[i], self.unit)
            self.pos[i] = self.pos[i] + value * self.unit
        return f"{axis}{value:g}" if abs(value) >= 1e-4 or value == 0 else f"{axis}{value:.5f}"


@st.composite
def programs(draw: st.DrawFn) -> str:
    w = _Writer(draw)
    coord = st.floats(-300.0, 300.0, allow_nan=False)
    w.block("G21", "G17", "G90", f"F{draw(st.integers(100, 30000))}")
    kinds = 2 * ["line", "line", "rapid", "arc", "arc", "arc", "arc_r", "arc_r", "circle", "units", "distance",
                 "plane"] + ["refused"]  # sampled uniformly (hypothesis shrinks toward the first)
    for n in range(draw(st.integers(2, 12))):
        kind = draw(st.sampled_from(kinds[:2] if n == 0 else kinds))
        if kind == "units":
            w.unit = INCH if draw(st.booleans()) else MM
            w.block("G20" if w.unit == INCH else "G21", f"F{draw(st.integers(4, 1000))}")
        elif kind == "distance":
            w.absolute = draw(st.booleans())
            w.block("G90" if w.absolute else "G91")
        elif kind == "plane":
            w.plane = draw(st.sampled_from([17, 18, 19]))
            w.block(f"G{w.plane}")
        elif kind in ("line", "rapid"):
            axes = draw(st.lists(st.sampled_from("XYZ"), min_size=1, max_size=3, unique=True))
            words = [w.axis_word(a, draw(coord)) for a in axes]
            w.block("G0" if kind == "rapid" else "G1", *words)
        elif kind == "refused":
            _refused_block(w, draw)
        else:
            _arc_block(w, draw, kind)
    w.block("M2")
    return "\n".join(w.lines) + "\n"


def _arc_block(w: _Writer, draw: st.DrawFn, kind: str) -> None:
    (a1, a2, an), (o1, o2) = PLANES[w.plane]
    i1, i2 = AXIS[a1], AXIS[a2]
    s1, s2 = w.pos[i1], w.pos[i2]
    ccw = draw(st.booleans())
    code = "G3" if ccw else "G2"
    helix = [w.axis_word(an, w.pos[AXIS[an]] + draw(st.floats(-20, 20)))] if draw(st.booleans()) else []
    if kind == "arc_r":
        chord_dir = draw(st.floats(-math.pi, math.pi))
        r = draw(st.floats(0.5, 150.0))
        chord = draw(st.floats(0.05, 1.0)) * 2 * r
        end1 = w.axis_word(a1, s1 + chord * math.cos(chord_dir))
        end2 = w.axis_word(a2, s2 + chord * math.sin(chord_dir))
        r_word = _fmt(r, w.unit) * (-1 if draw(st.booleans()) else 1)
        w.block(code, end1, end2, *helix, f"R{r_word:g}")
        return
    off1, off2 = _fmt(draw(st.floats(-100, 100)), w.unit), _fmt(draw(st.floats(-100, 100)), w.unit)
    if math.hypot(off1, off2) * w.unit < 0.1:
        off1 = _fmt(5.0, w.unit)
    c1, c2 = s1 + off1 * w.unit, s2 + off2 * w.unit
    offsets = [f"{o1}{off1:g}", f"{o2}{off2:g}"]
    if kind == "circle":  # end = start: a full circle, maybe with P turns
        turns = draw(st.sampled_from(["", "", "P2", "P3"]))
        w.block(code, *helix, *offsets, turns)
        return
    r = math.hypot(s1 - c1, s2 - c2)
    phi = draw(st.floats(-math.pi, math.pi))
    r *= draw(st.sampled_from(20 * [1.0] + [0.5, 1.5]))  # now and then an end off the circle: both must refuse
    end1 = w.axis_word(a1, c1 + r * math.cos(phi))
    end2 = w.axis_word(a2, c2 + r * math.sin(phi))
    w.block(code, end1, end2, *helix, *offsets)


def _refused_block(w: _Writer, draw: st.DrawFn) -> None:
    """A block both interpreters refuse (on that line), or one we refuse by design."""
    w.block(draw(st.sampled_from(["G1 X1 Q2", "G2 X1 Y1 R0.0001", "G1 X1 G0 Y1", "G5 X1 Y1", "M123",
                                  "G1 X1 E5", "G43 H1", "G92 X0", "G4", "G1 X[1+1]"])))


@settings(max_examples=GENERATED_PROGRAMS, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(programs())
def test_generated_programs_agree_with_linuxcnc(linuxcnc: LinuxCnc, text: str) -> None:
    assert compare(text, "gen.ngc", linuxcnc) is None, text


@st.composite
def kerf_programs(draw: st.DrawFn) -> str:
    """G41/G42 (D from the table, or G41.1/G42.1 with a width) around random lines and arcs: convex and concave
    corners, tangent joins, corners too tight for the kerf and entries too short, then G40 and an exit line."""
    w = _Writer(draw)
    w.unit = INCH if draw(st.sampled_from(4 * [False] + [True])) else MM
    w.block("G20" if w.unit == INCH else "G21", "G17", "G90", "F500")
    w.block("G0", w.axis_word("X", draw(st.floats(-30, 30))), w.axis_word("Y", draw(st.floats(-30, 30))))
    side = draw(st.sampled_from(["G41", "G42"]))
    width_mm = draw(st.sampled_from([0.2, 0.5, 1.0, 3.0]))
    if draw(st.booleans()):
        w.block(side, f"D{draw(st.integers(0, 3))}")
    else:
        w.block(f"{side}.1", f"D{_fmt(width_mm, w.unit):g}")
    coord = st.floats(-40.0, 40.0, allow_nan=False)
    for n in range(draw(st.integers(1, 8))):
        kind = draw(st.sampled_from(["line", "line", "arc", "arc_r", "rapid"] if n else ["line"]))
        if kind in ("line", "rapid"):
            w.block("G0" if kind == "rapid" else "G1", w.axis_word("X", draw(coord)), w.axis_word("Y", draw(coord)))
        else:
            _arc_block(w, draw, kind)
    w.block("G40")
    w.block("G1", w.axis_word("X", draw(coord)), w.axis_word("Y", draw(coord)))
    w.block("M2")
    return "\n".join(w.lines) + "\n"


@settings(max_examples=KERF_PROGRAMS, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(kerf_programs())
def test_generated_kerf_programs_agree_with_linuxcnc(linuxcnc: LinuxCnc, text: str) -> None:
    assert compare(text, "kerf.ngc", linuxcnc, KERF_WIDTHS_M) is None, text


def test_square_with_a_0_2_mm_kerf_is_offset_by_0_1_mm_as_linuxcnc(linuxcnc: LinuxCnc) -> None:
    text = ("G21 G90 F1000\nG0 X-5 Y-5\nM3\nG41 D1\nG1 X0 Y0\nG1 X10 Y0\nG1 X10 Y10\nG1 X0 Y10\nG1 X0 Y0\n"
            "G40\nG1 X-5 Y-5\nM5\nM2\n")
    assert KERF_WIDTHS_M[0] == 0.0002
    assert compare(text, "square.ngc", linuxcnc, KERF_WIDTHS_M) is None
    program = check_program(text, "square.ngc", kerf_widths_m=KERF_WIDTHS_M)[0]
    assert program is not None
    sides = [m.segment for m in program.moves if m.line in (6, 7, 8, 9) and isinstance(m.segment, Line)]
    corners = [tuple(np.round(s.end[:2] * 1e3, 12)) for s in sides]
    assert corners == [(9.9, 0.1), (9.9, 9.9), (0.1, 9.9), (0.1, 0.0)]  # 0.1 mm inside the 10 mm square


def test_compare_finds_a_wrong_move(linuxcnc: LinuxCnc, tmp_path: Path) -> None:
    """The oracle can fail: a program and another one's geometry disagree."""
    from trajectory_node import gcode

    real = gcode.check_program
    try:
        gcode_program = "G21 F100\nG1 X10 Y0\nG1 X10 Y10.000002\nM2\n"
        assert compare(gcode_program, "p.ngc", linuxcnc) is None
        shifted = "G21 F100\nG1 X10 Y0\nG1 X10 Y10.000004\nM2\n"
        import tests.oracle.differential as differential

        differential.check_program = lambda text, name, **kw: real(shifted, name, **kw)  # type: ignore[assignment]
        assert "end" in (compare(gcode_program, "p.ngc", linuxcnc) or "")
    finally:
        import tests.oracle.differential as differential

        differential.check_program = real  # type: ignore[assignment]
