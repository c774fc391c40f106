"""Planner: constant F on cuts, tangent junctions at F, stops elsewhere, S-curve ramps, exact derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from hybridpos.config import load_config
from hybridpos.geometry import end_point
from hybridpos.programs import corner_gcode, mousehole_gcode
from trajectory_node.gcode import parse_program
from trajectory_node.planner import plan_path

LIMITS = load_config().path_limits
DT = 1e-4


def _plan(text: str, limits=LIMITS):
    program = parse_program(text, "p.ngc", travel=load_config().travel)
    return program, plan_path(program, limits)


def _cruise_window(path, feed_m_s, t):
    """First and last time on the cut (laser on) at which the speed is F: the span between the ramps."""
    speed = np.linalg.norm(path.sample(t)[1], axis=1)
    laser = np.array([path.status_at(float(x)).laser_on for x in t])
    at_f = np.flatnonzero(laser & (speed >= feed_m_s * (1 - 1e-9)))
    return t[at_f[0]], t[at_f[-1]]


@pytest.mark.parametrize("text, feed_m_s", [
    (mousehole_gcode(21.0), 0.35),
    (corner_gcode(2.0, 21.0), 0.35),
    (corner_gcode(18.0, 50.0), 50.0 / 60.0),
    (corner_gcode(20.0, 21.0), 0.35),
])
def test_paper_programs_cut_at_constant_feed_within_0_1_percent(text: str, feed_m_s: float) -> None:
    program, path = _plan(text)
    assert path.feed_reductions == ()
    t = np.arange(0.0, path.duration_s, DT)
    t0, t1 = _cruise_window(path, feed_m_s, t)
    inside = t[(t >= t0) & (t <= t1)]
    speed = np.linalg.norm(path.sample(inside)[1], axis=1)
    np.testing.assert_allclose(speed, feed_m_s, rtol=1e-3)
    # the cruise covers every tangent junction of the cut: the cut is one chain ramped only at its ends
    # ... and it spans the whole cut but the two S-curve ramps, D = (F/2)·(F/a + a/j) each (F >= a²/j)
    a, j = LIMITS.cutting_acceleration_m_s2, LIMITS.cutting_jerk_m_s3
    ramp_m = feed_m_s / 2 * (feed_m_s / a + a / j)
    p_cruise = path.sample(np.array([t0, t1]))[0]
    grid_m = feed_m_s * DT
    assert np.linalg.norm(p_cruise[0] - program.moves[1].segment.start) == pytest.approx(ramp_m, abs=grid_m)
    assert np.linalg.norm(p_cruise[1] - end_point(program.moves[-1].segment)) == pytest.approx(ramp_m, abs=grid_m)


def test_setpoints_lie_on_the_programmed_geometry_within_0_1_um() -> None:
    program, path = _plan(mousehole_gcode(21.0))
    t = np.arange(0.0, path.duration_s, 1e-4)
    p = path.sample(t)[0]
    d = np.min([seg.distance_xy(p[:, :2]) for seg in (m.segment for m in program.moves)], axis=0)
    assert d.max() < 1e-7
    assert np.abs(p[:, 2]).max() == 0.0


@pytest.mark.parametrize("text", [mousehole_gcode(21.0), corner_gcode(2.0, 21.0), corner_gcode(18.0, 50.0)])
def test_velocity_and_acceleration_are_the_derivatives_of_position(text: str) -> None:
    _, path = _plan(text)
    h = 1e-6
    t = np.linspace(0.0, path.duration_s, 3001)[1:-1]
    p_minus, v_minus, _ = path.sample(t - h)
    p_plus, v_plus, _ = path.sample(t + h)
    _, v, a = path.sample(t)
    np.testing.assert_allclose((p_plus - p_minus) / (2 * h), v, atol=1e-6)
    # a steps at tangent junctions (κ jumps) and at jerk-phase boundaries only in its derivative
    fd_a = (v_plus - v_minus) / (2 * h)
    ok = np.linalg.norm(fd_a - a, axis=1) < 1e-3
    assert ok.mean() > 0.995


def test_tangent_junctions_pass_at_feed_with_the_intended_step_in_normal_acceleration() -> None:
    _, path = _plan(corner_gcode(2.0, 21.0))
    # the corner arc: |a| = v²/r = 61.25 m/s² while on it, 0 on the legs at cruise
    t = np.arange(0.0, path.duration_s, 1e-4)
    status = np.array([path.status_at(float(x)).move_index for x in t])
    _, v, a = path.sample(t)
    on_arc = status == 2
    np.testing.assert_allclose(np.linalg.norm(a[on_arc], axis=1), 0.35**2 / 0.002, rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(v[on_arc], axis=1), 0.35, rtol=1e-12)


def _time_of_move_change(path, move_index: int) -> float:
    """Bisection on the status for the instant move `move_index` begins."""
    lo, hi = 0.0, path.duration_s
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if path.status_at(mid).move_index < move_index else (lo, mid)
    return hi


def test_non_tangent_corner_stops_at_rest_and_rapid_to_cut_stops() -> None:
    _, path = _plan("G0 X10\nG1 X20 F6000\nG1 Y10\nM2")
    for move, corner in ((1, [0.010, 0, 0]), (2, [0.020, 0, 0])):
        t_c = _time_of_move_change(path, move)
        p, v, a = path.sample(np.array([t_c, t_c]))
        np.testing.assert_allclose(p[0], corner, atol=1e-12)
        assert np.linalg.norm(v[0]) < 1e-12 and np.linalg.norm(a[0]) < 1e-9


def test_rapids_use_the_rapid_limits_and_end_at_rest() -> None:
    _, path = _plan("G0 X500")
    t = np.arange(-0.1, path.duration_s + 0.1, 1e-4)
    p, v, a = path.sample(t)
    speed = np.linalg.norm(v, axis=1)
    assert speed.max() == pytest.approx(LIMITS.rapid_velocity_m_s, rel=1e-9)
    assert np.abs(a).max() <= LIMITS.rapid_acceleration_m_s2 * (1 + 1e-9)
    np.testing.assert_allclose(p[-1], [0.5, 0, 0], atol=1e-12)
    np.testing.assert_array_equal(v[t < 0], 0.0)
    np.testing.assert_array_equal(v[t > path.duration_s], 0.0)
    np.testing.assert_array_equal(a[t > path.duration_s], 0.0)


def test_small_and_large_sample_calls_agree() -> None:
    _, path = _plan(mousehole_gcode(21.0))
    t = np.linspace(-0.05, path.duration_s + 0.05, 997)
    big = path.sample(t)
    small = [path.sample(t[i:i + 2]) for i in range(0, len(t) - 1, 2)]
    for k in range(3):
        np.testing.assert_allclose(np.concatenate([s[k] for s in small]), big[k][:len(t) - 1], rtol=0, atol=1e-13)


def test_status_follows_lines_laser_and_completion() -> None:
    program, path = _plan(mousehole_gcode(21.0))
    t = np.arange(0.0, path.duration_s + 0.01, 1e-3)
    seq = [path.status_at(float(x)) for x in t]
    lines = [s.line for s in seq]
    assert sorted(set(lines)) == [m.line for m in program.moves]
    assert lines == sorted(lines)
    assert not seq[0].laser_on and seq[len(seq) // 2].laser_on
    assert seq[-1].done and not seq[-20].done


def test_feed_reductions_are_reported_with_line_value_and_reason() -> None:
    limits = LIMITS.model_copy(update={"max_feed_m_s": 0.5})
    text = "G1 X100 F60000\nG1 X200 F21000\nG3 X201 Y1 I0 J1\nG1 X201 Y50\nG1 X220\nG1 Y50.01"
    _, path = _plan(text, limits)
    reasons = {r.line: r for r in path.feed_reductions}
    assert sorted(reasons) == [1, 3, 6]
    assert reasons[1].planned_m_s == pytest.approx(0.5) and "max_feed_m_s" in reasons[1].reason
    # r = 1 mm at 21 m/min needs 122.5 m/s² > 100: u = √(100 · 0.001) = 0.316 m/s
    assert reasons[3].planned_m_s == pytest.approx(np.sqrt(0.1), rel=1e-9) and "centripetal" in reasons[3].reason
    assert "too short" in reasons[6].reason and reasons[6].planned_m_s < 0.35
    assert "line 3: F 21 m/min reduced to 18.97 m/min" in reasons[3].describe()


def test_dwell_holds_at_rest() -> None:
    _, no_dwell = _plan("G1 X10 F6000\nG1 Y10")
    _, dwell = _plan("G1 X10 F6000\nG4 P0.25\nG1 Y10")
    assert dwell.duration_s == pytest.approx(no_dwell.duration_s + 0.25, rel=1e-12)
    t_stop = dwell.duration_s / 2
    p, v, _ = dwell.sample(np.array([t_stop - 0.1, t_stop, t_stop + 0.1]))
    np.testing.assert_allclose(p, [[0.01, 0, 0]] * 3, atol=1e-12)
    np.testing.assert_array_equal(v, 0.0)
    assert dwell.status_at(t_stop).line == 2


def test_path_points_cover_the_path_at_the_spacing() -> None:
    program, path = _plan(mousehole_gcode(21.0))
    pts = path.path_points(1e-3)
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert step.max() <= 1e-3 + 1e-12
    np.testing.assert_allclose(pts[0], [0, 0, 0], atol=0)
    np.testing.assert_allclose(pts[-1], end_point(program.moves[-1].segment), atol=1e-15)
