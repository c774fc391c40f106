"""G64 P: non-tangent line corners are blended by tangent fillets within the tolerance and passed at speed."""

from __future__ import annotations

import numpy as np
import pytest

from hybridpos.config import load_config
from hybridpos.geometry import Arc, Line
from trajectory_node.gcode import parse_program
from trajectory_node.planner import plan_path

LIMITS = load_config().path_limits


def _plan(text: str):
    program = parse_program(text, "b.ngc")
    return program, plan_path(program, LIMITS)


@pytest.mark.parametrize("corner_deg", [90.0, 30.0, 150.0])
def test_blended_corner_stays_within_p_and_keeps_the_feed(corner_deg: float) -> None:
    phi = np.radians(corner_deg)
    x2, y2 = 50 + 50 * np.cos(phi), 50 * np.sin(phi)
    program, path = _plan(f"G64 P0.5\nG1 X50 Y0 F6000\nG1 X{x2:.9f} Y{y2:.9f}")
    assert [type(s) for s in path.segments] == [Line, Arc, Line]
    assert path.feed_reductions == ()
    t = np.arange(0.0, path.duration_s, 1e-4)
    p, v, _ = path.sample(t)
    d = np.min([m.segment.distance_xy(p[:, :2]) for m in program.moves], axis=0)
    assert d.max() <= 0.5e-3 * (1 + 1e-9)
    near_corner = np.linalg.norm(p[:, :2] - [0.05, 0.0], axis=1) < 2e-3
    np.testing.assert_allclose(np.linalg.norm(v[near_corner], axis=1), 0.1, rtol=1e-9)
    fillet = path.segments[1]
    corner_gap = np.min(np.linalg.norm(fillet.point(np.linspace(0, fillet.length, 2001))[:, :2] - [0.05, 0], axis=1))
    if corner_deg == 90.0:  # tangent distance l = r·tan(δ/2) fits: the deviation is exactly P
        assert corner_gap == pytest.approx(0.5e-3, rel=1e-6)


def test_blend_tangent_distance_is_capped_at_half_a_short_line() -> None:
    # a large P: each fillet's tangent distance is capped at half the 4 mm middle line, which vanishes
    _, path = _plan("G64 P5\nG1 X10 F6000\nG1 X10 Y4\nG1 X20 Y4")
    assert [type(s) for s in path.segments] == [Line, Arc, Arc, Line]
    np.testing.assert_allclose([path.segments[0].length, path.segments[3].length], [8e-3, 8e-3], atol=1e-12)
    np.testing.assert_allclose([path.segments[1].radius_m, path.segments[2].radius_m], [2e-3, 2e-3], atol=1e-12)


def test_g61_after_g64_stops_at_rest_again() -> None:
    _, path = _plan("G64 P0.5\nG1 X50 F6000\nG61\nG1 Y50\nG1 X0")
    assert sum(isinstance(s, Arc) for s in path.segments) == 1
