"""Property tests: any text gives a Program or ProgramErrors only; valid random programs join exactly."""

from __future__ import annotations

import contextlib
import itertools
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybridpos.config import load_config
from hybridpos.errors import ProgramError
from hybridpos.geometry import end_point, start_point
from trajectory_node import gcode
from trajectory_node.gcode import check_program, parse_program
from trajectory_node.planner import plan_path

CONFIG = load_config()

WORDS = ["G0", "G1", "G2", "G3", "G4", "G17", "G18", "G19", "G20", "G21", "G90", "G91", "G90.1", "G91.1",
         "G61", "G61.1", "G64", "G80", "M2", "M3", "M5", "M30", "X", "Y", "Z", "I", "J", "K", "R", "P", "F", "S",
         "N", "T", "(", ")", ";", "%", "[", "#", "O", "-", ".", " ", "\n", "e", "inf", "nan"]
gcodeish = st.lists(st.one_of(st.sampled_from(WORDS), st.integers(-2000, 2000).map(str),
                              st.floats(-1e4, 1e4, allow_nan=False).map(lambda v: f"{v:.3f}")),
                    max_size=40).map("".join)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from("GMXYZIJKRFPSNTDEOAgmxyzijeo"),
                          st.sampled_from(["1", "-2.5", "+.5", "10.", "007", "1e5", "1.5.", "", "-"])).map("".join),
                min_size=1, max_size=12).map(" ".join))
def test_the_split_read_of_plain_lines_gives_the_words_of_the_general_read(text: str) -> None:
    """A line of upper-case words one space apart is split (the fast path); with a leading space the general loop
    reads it: the same words one column later, or the same error."""
    try:
        words = gcode._tokenize(text)
    except gcode._BlockError as exc:
        with pytest.raises(gcode._BlockError) as general:
            gcode._tokenize(" " + text)
        assert (general.value.col, general.value.message) == (exc.col + 1, exc.message)
        return
    assert [(letter, number, col + 1) for letter, number, col in words] == gcode._tokenize(" " + text)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.text(max_size=200), gcodeish))
def test_arbitrary_text_gives_a_program_or_program_errors_only(text: str) -> None:
    program, errors = check_program(text, "fuzz.ngc", travel=CONFIG.travel)
    assert (program is None) == bool(errors)
    for err in errors:
        assert isinstance(err, ProgramError) and str(err).startswith("fuzz.ngc:")
    with contextlib.suppress(ProgramError):
        parse_program(text, "fuzz.ngc")


@st.composite
def valid_programs(draw: st.DrawFn) -> str:
    """Random lines (G0/G1, absolute or incremental) and arcs (I/J or R) with ends exactly on their circles."""
    lines = ["G21 G17 F" + str(draw(st.integers(100, 30000))), "G0 X10 Y10"]
    x = y = 10.0
    coord = st.floats(-400, 400, allow_nan=False).map(lambda v: round(v, 3))
    for _ in range(draw(st.integers(1, 12))):
        kind = draw(st.sampled_from(["G0", "G1", "G1 G91", "G2", "G3", "G2 R", "G3 R"]))
        if kind.startswith(("G0", "G1")):
            nx, ny = draw(coord), draw(coord)
            if "G91" in kind:
                lines += [f"G1 G91 X{nx - x:.3f} Y{ny - y:.3f}", "G90"]
                nx, ny = x + round(nx - x, 3), y + round(ny - y, 3)
            else:
                lines.append(f"{kind} X{nx:.3f} Y{ny:.3f}")
        else:
            r = draw(st.floats(0.5, 200))
            phi0 = draw(st.floats(-math.pi, math.pi))
            dphi = draw(st.floats(0.05, 3.0))
            cx, cy = x - r * math.cos(phi0), y - r * math.sin(phi0)
            phi1 = phi0 + (dphi if kind.startswith("G3") else -dphi)
            nx, ny = round(cx + r * math.cos(phi1), 6), round(cy + r * math.sin(phi1), 6)
            if kind.endswith("R"):
                lines.append(f"{kind[:2]} X{nx:.6f} Y{ny:.6f} R{r if dphi <= math.pi else -r:.9f}")
            else:
                lines.append(f"{kind} X{nx:.6f} Y{ny:.6f} I{cx - x:.9f} J{cy - y:.9f}")
        x, y = nx, ny
    return "\n".join(lines)


@settings(max_examples=150, deadline=None)
@given(valid_programs())
def test_random_valid_programs_parse_to_segments_that_join_exactly(text: str) -> None:
    program = parse_program(text, "rand.ngc", travel=CONFIG.travel)
    segments = [m.segment for m in program.moves]
    np.testing.assert_array_equal(start_point(segments[0]), [0.0, 0.0, 0.0])
    for a, b in itertools.pairwise(segments):
        np.testing.assert_allclose(end_point(a), start_point(b), rtol=0, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(valid_programs())
def test_random_valid_programs_plan_within_the_limits_and_end_at_the_last_point(text: str) -> None:
    program = parse_program(text, "rand.ngc", travel=CONFIG.travel)
    limits = CONFIG.path_limits
    path = plan_path(program, limits)
    t = np.linspace(0.0, path.duration_s, 4001)
    p, v, _ = path.sample(t)
    top = max(limits.max_feed_m_s, limits.rapid_velocity_m_s)
    assert np.linalg.norm(v, axis=1).max() <= top * (1 + 1e-9)
    np.testing.assert_allclose(p[-1], end_point(program.moves[-1].segment), atol=1e-9)


def test_hypothesis_runs_derandomised_unless_another_profile_is_chosen() -> None:
    """tests/conftest.py: HYPOTHESIS_PROFILE=ci (the default) tries the same examples on every run."""
    profile = os.environ.get("HYPOTHESIS_PROFILE", "ci")
    assert settings.get_current_profile_name() == profile
    assert settings.default.derandomize == (profile == "ci") and settings.default.database is None
