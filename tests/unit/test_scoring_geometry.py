"""Nearest points in the XY plane (geometry.nearest_xy), which scoring builds on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridpos.geometry import Arc, Line


def brute_force_nearest(seg: Line | Arc, xy: np.ndarray, n: int = 50_001) -> np.ndarray:
    pts = seg.point(np.linspace(0.0, seg.length, n))[:, :2]
    return np.array([np.min(np.linalg.norm(pts - q, axis=1)) for q in xy])


def test_nearest_on_a_g17_arc_gives_the_arc_length_of_the_foot_point() -> None:
    arc = Arc(np.array([0.1, 0.2, 0.0]), 0.018, 0.3, -1.5, 0.0, 0.004)  # clockwise, helical in z
    phi = np.array([0.3, 0.3 - 0.5, 0.3 - 1.5])
    radius = np.array([0.017, 0.020, 0.018])
    xy = arc.center[:2] + radius[:, None] * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    d, s = arc.nearest_xy(xy)
    assert d == pytest.approx([0.001, 0.002, 0.0], abs=1e-15)
    assert s == pytest.approx(np.array([0.0, 0.5, 1.5]) / 1.5 * arc.length, abs=1e-12)
    assert arc.point(s)[:, 2] == pytest.approx([0.0, 0.004 / 3, 0.004], abs=1e-15)


def test_nearest_beyond_a_g17_arc_is_the_nearer_end() -> None:
    arc = Arc(np.zeros(3), 0.01, 0.0, math.pi / 2, 0.0, 0.0)
    d, s = arc.nearest_xy(np.array([[0.02, -0.001], [-0.001, 0.02]]))
    assert s == pytest.approx([0.0, arc.length])
    assert d == pytest.approx([math.hypot(0.01, 0.001), math.hypot(0.001, 0.01)], abs=1e-15)


@pytest.mark.parametrize("plane", [18, 19])
def test_nearest_on_an_arc_outside_the_xy_plane_matches_brute_force(plane: int) -> None:
    arc = Arc(np.array([0.01, 0.3, 0.02]), 0.005, 0.2, 2.0, 0.1, 0.12, plane=plane)
    xy = np.random.default_rng(7).uniform(-0.02, 0.04, (60, 2)) + [0.0, 0.3]
    d, s = arc.nearest_xy(xy)
    assert d == pytest.approx(brute_force_nearest(arc, xy), abs=1e-9)
    assert np.linalg.norm(arc.point(s)[:, :2] - xy, axis=1) == pytest.approx(d, abs=1e-15)


def test_nearest_on_a_line_clamps_to_its_ends() -> None:
    seg = Line(np.array([0.0, 0.0, 0.0]), np.array([0.02, 0.0, 0.01]))
    d, s = seg.nearest_xy(np.array([[0.01, 0.003], [-0.004, 0.003], [0.03, 0.0]]))
    assert d == pytest.approx([0.003, 0.005, 0.01], abs=1e-15)
    assert s == pytest.approx(np.array([0.5, 0.0, 1.0]) * seg.length, abs=1e-15)


def test_nearest_on_a_vertical_line_is_its_start() -> None:
    seg = Line(np.array([0.01, 0.0, 0.0]), np.array([0.01, 0.0, -0.002]))
    d, s = seg.nearest_xy(np.array([[0.01, 0.004]]))
    assert d == pytest.approx([0.004]) and s == pytest.approx([0.0])


def test_nearest_segment_of_many_points_is_the_minimum_over_all_segments() -> None:
    from hybridpos.scoring import _nearest
    from tests.unit.scoring_synth import serpentine

    segs = [*serpentine(), Arc(np.array([0.03, 0.02, 0.0]), 0.004, 0.0, 2.0, 0.0, 0.0, plane=18)]
    pts = np.random.default_rng(3).uniform([-0.01, -0.01, 0.0], [0.04, 0.06, 0.0], (5000, 3))
    near = _nearest(segs, pts)
    all_d = np.array([seg.distance_xy(pts[:, :2]) for seg in segs])
    assert near.distance_m == pytest.approx(all_d.min(axis=0), abs=0.0)
    assert np.all(all_d[near.segment, np.arange(len(pts))] == near.distance_m)
