"""Scoring (DESIGN §9) on synthetic recordings with known injected errors (see scoring_synth)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hybridpos.errors import BagError
from hybridpos.geometry import Arc, Segment, end_point, start_point
from hybridpos.scoring import ON_PATH_TOLERANCE_M
from tests.unit.scoring_synth import (
    ARC,
    CONTOUR,
    FEED_M_S,
    FINE_PER_CYCLE,
    MM,
    T_NS,
    UM,
    Chain,
    contour_chain,
    dwell,
    line,
    move,
    normal_xy,
    offset_normal,
    recording,
    score,
    serpentine,
)

# --- contour error -----------------------------------------------------------------------------------


def test_exact_tcp_scores_zero_error() -> None:
    s = score(recording(contour_chain()), CONTOUR)
    assert s.contour.max_m < 1e-12
    assert s.contour_true.max_m < 1e-12
    assert s.focus.max_m < 1e-12


def test_constant_offset_normal_to_a_line_is_the_error() -> None:
    cut = [line(-0.05, 0.2, 0.05, 0.25)]
    s = score(recording(contour_chain(cut, lead_cycles=0), actual=offset_normal(37 * UM)), cut)
    for value in (s.contour.max_m, s.contour.rms_m, s.contour.p95_m, s.segments[0].max_m, s.segments[0].rms_m):
        assert value == pytest.approx(37 * UM, abs=1e-9)


@pytest.mark.parametrize("sweep_rad", [math.pi / 3, -2 * math.pi])  # a G3 arc and a full G2 circle
def test_constant_offset_normal_to_an_arc_is_the_error(sweep_rad: float) -> None:
    arc = Arc(np.array([0.3, -0.1, 0.0]), 18 * MM, 0.4, sweep_rad, 0.0, 0.0)
    s = score(recording(contour_chain([arc], lead_cycles=0), actual=offset_normal(-55 * UM)), [arc])
    assert s.contour.max_m == pytest.approx(55 * UM, abs=1e-9)
    assert s.contour.rms_m == pytest.approx(55 * UM, abs=1e-9)
    assert s.segments[0].kind == "arc" and s.segments[0].radius_m == pytest.approx(18 * MM)


def test_radius_error_on_the_arc_is_attributed_to_the_arc() -> None:
    d_radius = 12 * UM

    def bigger_arc(t: np.ndarray, p: np.ndarray, tan: np.ndarray) -> np.ndarray:
        rel = p[:, :2] - ARC.center[:2]
        r = np.linalg.norm(rel, axis=1, keepdims=True)
        on_arc = np.abs(r[:, 0] - ARC.radius_m) < 1e-12
        on_arc &= (rel[:, 0] >= -1e-12) & (rel[:, 1] <= 1e-12)  # the quarter x >= cx, y <= cy
        q = p.copy()
        q[on_arc, :2] = ARC.center[:2] + rel[on_arc] * (1 + d_radius / ARC.radius_m)
        return q

    s = score(recording(contour_chain(), actual=bigger_arc), CONTOUR)
    line_in, arc, line_out = s.segments
    assert arc.max_m == pytest.approx(d_radius, abs=1e-9)
    assert arc.rms_m == pytest.approx(d_radius, abs=1e-9)
    assert s.contour.max_m == pytest.approx(d_radius, abs=1e-9)
    for seg in (line_in, line_out):  # exact but for the tangent junction sample, a tie between neighbours
        assert seg.max_m <= d_radius + 1e-12 and seg.rms_m < 0.2 * d_radius
    assert sum(seg.n_samples for seg in s.segments) == s.contour.n_samples


def test_an_error_only_between_control_ticks_is_seen() -> None:
    bump = 80 * UM  # δ·sin(π τ/T): zero at every tick t_k, δ in mid-cycle

    def between_ticks(t: np.ndarray, p: np.ndarray, tan: np.ndarray) -> np.ndarray:
        phase = np.sin(np.pi * (t % T_NS) / T_NS)
        return p + (bump * phase)[:, None] * normal_xy(tan)

    rec = recording(contour_chain(), actual=between_ticks)
    s = score(rec, CONTOUR)
    assert s.contour.max_m == pytest.approx(bump, abs=1e-9)
    assert s.contour.rms_m == pytest.approx(bump * math.sqrt(0.45), rel=0.02)  # mean of sin² over 10 samples
    # the same TCP read only at the ticks is exact: a tick-rate score could not see the bump
    at_ticks = rec.tcp_actual.times_ns % T_NS == 0
    on_tick = np.min([seg.distance_xy(rec.tcp_actual.points_m[at_ticks, :2]) for seg in CONTOUR], axis=0)
    assert on_tick.max() < 1e-12


def test_tcp_true_is_scored_separately() -> None:
    chain = contour_chain(lead_cycles=0)
    s = score(recording(chain, actual=offset_normal(3 * UM), true=offset_normal(400 * UM)), CONTOUR)
    assert s.contour.max_m == pytest.approx(3 * UM, abs=1e-9)
    assert s.contour_true.max_m == pytest.approx(400 * UM, abs=1e-9)
    assert s.segments[1].max_true_m == pytest.approx(400 * UM, abs=1e-9)


def test_focus_error_is_z_minus_programmed_z() -> None:
    z_m = 2 * MM
    cut = [line(0.0, 0.0, 20 * MM, 0.0, z_m), Arc(np.array([20 * MM, 6 * MM, 0.0]), 6 * MM, -math.pi / 2,
                                                    math.pi, z_m, z_m)]

    def low(t: np.ndarray, p: np.ndarray, tan: np.ndarray) -> np.ndarray:
        return p - np.array([0.0, 0.0, 7 * UM])

    s = score(recording(contour_chain(cut), actual=low), cut)
    assert s.focus.max_m == pytest.approx(7 * UM, abs=1e-9)
    assert s.focus_signed_mean_m == pytest.approx(-7 * UM, abs=1e-9)
    assert s.contour.max_m < 1e-12


# --- cutting time ----------------------------------------------------------------------------------------


def two_cuts_chain() -> tuple[Chain, list[Segment], tuple[int, int]]:
    """Cut A, rapid to B (off the geometry), cut B; returns the chain, the cuts and the rapid's time span."""
    a, b = line(0.0, 0.0, 20 * MM, 0.0), line(20 * MM, 30 * MM, 0.0, 30 * MM)
    rapid = line(20 * MM, 0.0, 20 * MM, 30 * MM)
    pieces = [dwell(start_point(a), 5), move(a, FEED_M_S), dwell(end_point(a), 3), move(rapid, 0.5),
              dwell(start_point(b), 3), move(b, FEED_M_S), dwell(end_point(b), 5)]
    chain = Chain(pieces)
    return chain, [a, b], (chain.piece_start_ns(3), chain.piece_start_ns(4))


def test_rapids_between_cuts_are_excluded() -> None:
    chain, cuts, (r0, r1) = two_cuts_chain()

    def wild_rapid(t: np.ndarray, p: np.ndarray, tan: np.ndarray) -> np.ndarray:
        q = p.copy()
        q[(t > r0) & (t < r1), 0] += 2 * MM  # 2 mm off during the rapid
        return q

    s = score(recording(chain, actual=wild_rapid), cuts)
    assert s.contour.max_m < ON_PATH_TOLERANCE_M
    # cutting time: both cuts (200 ms each) and the dwells at their ends (5 + 3 + 3 + 5 ms), the first sample
    # (one fine step), plus the samples of the rapid whose setpoint is within the on-path tolerance of a cut
    inside = 5e-3 + 200e-3 + 3e-3 + 3e-3 + 200e-3 + 5e-3 + 1e-4
    assert inside <= s.cutting_time_s <= inside + 4e-4


def test_window_runs_from_arrival_at_the_first_start_to_departure_from_the_last_end() -> None:
    cut = line(0.0, 0.0, 20 * MM, 0.0)
    back = line(20 * MM, 0.0, 0.0, 0.0)  # rapids over the cut itself, on the geometry: only the window drops them
    chain = Chain([dwell(end_point(cut), 4), move(back, 0.5), dwell(start_point(cut), 6), move(cut, FEED_M_S),
                   dwell(end_point(cut), 7), move(back, 0.5), dwell(start_point(cut), 4)])
    t_start, t_end = chain.piece_start_ns(2), chain.piece_start_ns(5)

    def off_outside(t: np.ndarray, p: np.ndarray, tan: np.ndarray) -> np.ndarray:
        q = p.copy()
        q[(t < t_start) | (t > t_end), 1] += 1 * MM
        return q

    s = score(recording(chain, actual=off_outside), [cut])
    assert s.window_start_s == pytest.approx(t_start * 1e-9, abs=1e-12)
    assert s.window_end_s == pytest.approx(t_end * 1e-9, abs=1e-12)
    assert s.contour.max_m < 1e-12
    assert s.n_window_samples == (t_end - t_start) // (T_NS // FINE_PER_CYCLE) + 1


def test_recording_that_never_reaches_the_cut_is_refused() -> None:

    far = [line(0.5, 0.5, 0.6, 0.5)]
    with pytest.raises(BagError, match="never reaches the start"):
        score(recording(contour_chain()), far)


# --- path speed ------------------------------------------------------------------------------------------


def test_tcp_on_the_planned_speed_has_no_speed_deviation() -> None:
    s = score(recording(contour_chain()), CONTOUR)
    # the fine-sample polyline is short of the arc by (v Δt / R)² / 24 = 1.6e-7 relative
    assert s.speed.max_deviation_pct == pytest.approx(0.0, abs=1e-4)
    assert s.speed.mean_m_s == pytest.approx(FEED_M_S, rel=1e-6)
    assert [seg.feed_m_s for seg in s.segments] == pytest.approx([FEED_M_S] * 3, rel=1e-12)
    # the setpoint is at feed on (20, 300] ms; whole 1 ms windows fit for 20.6 ... 299.5 ms (2790 samples)
    assert s.speed.n_samples == 2790
    assert s.speed.at_feed_fraction == pytest.approx(2790 / s.contour.n_samples)


def test_speed_ripple_along_the_path_is_measured_over_one_ms() -> None:
    cut = [line(0.0, 0.0, 50 * MM, 0.0)]
    chain = contour_chain(cut)
    amplitude = 0.01 * FEED_M_S  # 1 % speed ripple at 20 Hz
    f_hz = 20.0

    def ripple(t: np.ndarray, p: np.ndarray, tan: np.ndarray) -> np.ndarray:
        return p + (amplitude / (2 * np.pi * f_hz) * np.sin(2 * np.pi * f_hz * t * 1e-9))[:, None] * tan

    s = score(recording(chain, actual=ripple), cut)
    attenuation = np.sinc(f_hz * 1e-3)  # a 1 ms moving average of a sine
    assert abs(s.speed.max_deviation_pct) == pytest.approx(1.0 * attenuation, abs=0.01)
    assert s.speed.rms_deviation_pct == pytest.approx(1.0 * attenuation / math.sqrt(2), rel=0.05)


def test_programmed_feed_not_reached_shows_as_no_time_at_feed() -> None:
    s = score(recording(contour_chain()), CONTOUR, feeds_m_s=[1.02 * FEED_M_S] * 3, lines=[4, 5, 6])
    assert s.speed.at_feed_fraction == 0.0 and s.speed.max_deviation_pct is None
    assert [seg.line for seg in s.segments] == [4, 5, 6]
    s = score(recording(contour_chain()), CONTOUR, feeds_m_s=[FEED_M_S] * 3)
    assert s.speed.max_deviation_pct == pytest.approx(0.0, abs=1e-4)


# --- scanner ---------------------------------------------------------------------------------------------


def test_scanner_use_and_saturation_time_over_the_cut() -> None:
    _, cuts, _ = two_cuts_chain()
    chain = two_cuts_chain()[0]
    k = chain.end_ns // T_NS
    state, cmd = np.zeros((k, 3)), np.zeros((k, 3))
    first_cut = 5 + 10  # a cycle inside cut A
    state[first_cut: first_cut + 50, 0] = 10 * MM  # 50 % of the x field
    state[first_cut + 60: first_cut + 65, 1] = -20 * MM  # at the y limit for 5 cycles
    cmd[first_cut + 60: first_cut + 65, 1] = -25 * MM  # ... because the command is beyond it
    cmd[first_cut + 80: first_cut + 83, 0] = 21 * MM  # beyond the x field for 3 cycles, the state clamps
    state[first_cut + 80: first_cut + 83, 0] = 19.9 * MM
    rapid = chain.piece_start_ns(3) // T_NS
    state[rapid + 10: rapid + 13, 2] = 5 * MM  # during the rapid between the cuts: not counted
    cmd[rapid + 10: rapid + 13, 2] = 9 * MM
    s = score(recording(chain, scanner_state=state, scanner_cmd=cmd), cuts).scanner
    assert s.max_abs_m == pytest.approx((19.9 * MM, 20 * MM, 0.0), abs=1e-15)
    assert s.use_pct == pytest.approx((99.5, 100.0, 0.0))
    assert s.saturation_time_per_axis_s == pytest.approx((3e-3, 5e-3, 0.0), abs=1e-12)
    assert s.saturation_time_s == pytest.approx(8e-3, abs=1e-12)


def test_ideal_scanner_at_rest_is_not_saturated() -> None:
    s = score(recording(contour_chain()), CONTOUR).scanner
    assert s.saturation_time_s == 0.0 and s.max_abs_m == (0.0, 0.0, 0.0)


# --- output ------------------------------------------------------------------------------------------------


def test_score_dict_is_strict_json() -> None:
    s = score(recording(contour_chain()), CONTOUR, feeds_m_s=[1.02 * FEED_M_S] * 3)
    data = json.loads(json.dumps(s.to_dict(), allow_nan=False))
    assert data["contour"]["max_m"] == s.contour.max_m and data["speed"]["mean_m_s"] is None
    assert len(data["segments"]) == 3


def test_scoring_2000_cycles_of_a_serpentine_finds_the_offsets() -> None:
    """(How fast: `hybridpos bench graph`, scoring per cycle, a bound row.)"""
    segs = serpentine()
    chain = Chain([dwell(start_point(segs[0]), 10), *[move(s, 0.09) for s in segs], dwell(end_point(segs[-1]), 10)])
    rec = recording(chain, actual=offset_normal(5 * UM), true=offset_normal(20 * UM))
    assert len(rec.setpoint.stamps_ns) == pytest.approx(2000, rel=0.01)
    s = score(rec, segs)
    assert s.contour.max_m == pytest.approx(5 * UM, abs=1e-9)
    assert s.contour_true.max_m == pytest.approx(20 * UM, abs=1e-9)


def test_no_point_near_the_geometry_gives_empty_nearest_points_not_an_error() -> None:
    """A run stopped as its setpoint reached the cut has no candidate sample: the SIGTERM test of the launcher
    once ended in a TypeError here (the along-path position s_m was missing from the empty result)."""
    from hybridpos.scoring import _nearest

    near = _nearest([line(0.0, 0.0, 20 * MM, 0.0, 0.0)], np.zeros((0, 3)))
    assert [a.shape for a in (near.distance_m, near.segment, near.z_m, near.s_m)] == [(0,)] * 4
