"""The spatial index of scoring gives what evaluating every segment for every point gives, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridpos.bench.score_speed import bench_score, serpentine_program
from hybridpos.geometry import Arc, Line, Segment
from hybridpos.nearest import SegmentIndex
from trajectory_node.gcode import parse_program


def _brute(segments: list[Segment], xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    best_d, best_i, best_s = np.full(len(xy), np.inf), np.zeros(len(xy), dtype=np.intp), np.zeros(len(xy))
    for i, seg in enumerate(segments):
        d, s = seg.nearest_xy(xy)
        closer = d < best_d
        best_d[closer], best_i[closer], best_s[closer] = d[closer], i, s[closer]
    return best_d, best_i, best_s


def _mixed(rng: np.random.Generator) -> list[Segment]:
    segs: list[Segment] = []
    for _ in range(60):
        c = rng.uniform(-0.05, 0.05, 3)
        kind = rng.integers(4)
        if kind == 0:
            segs.append(Line(c, c + rng.uniform(-0.02, 0.02, 3)))
        elif kind == 1:  # vertical: a point in XY
            segs.append(Line(c, c + np.array([0.0, 0.0, 0.01])))
        elif kind == 2:
            segs.append(Arc(c, float(rng.uniform(1e-4, 0.02)), float(rng.uniform(-3, 3)), float(rng.uniform(-7, 7)),
                            float(c[2]), float(c[2] + rng.uniform(-0.01, 0.01)), 17))
        else:
            segs.append(Arc(c, float(rng.uniform(1e-3, 0.02)), float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)),
                            float(c[1]), float(c[1] + rng.uniform(-0.01, 0.01)), int(rng.choice([18, 19]))))
    return segs


@pytest.mark.parametrize("seed", range(4))
def test_index_equals_brute_force_near_far_and_on_ties(seed: int) -> None:
    rng = np.random.default_rng(seed)
    segments = _mixed(rng)
    segments.append(segments[3])  # an exact duplicate: the lower index must win, as in the brute force
    on = np.concatenate([seg.point(np.linspace(0, seg.length, 7))[:, :2] for seg in segments])
    xy = np.concatenate([on, on + rng.normal(0, 1e-5, on.shape), rng.uniform(-0.3, 0.3, (500, 2))])
    got = SegmentIndex(segments, spacing_m=2e-3).nearest(xy)
    want = _brute(segments, xy)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)


def test_points_far_from_a_finely_sampled_path_take_the_ball_query() -> None:
    segments: list[Segment] = [Line(np.array([x, 0.0, 0.0]), np.array([x + 1e-3, 0.0, 0.0]))
                               for x in np.arange(0.0, 0.1, 1e-3)]
    xy = np.array([[0.05, 0.02], [0.0123, -0.5], [0.2, 0.0]])  # discs holding far more than 16 samples
    got = SegmentIndex(segments, spacing_m=1e-4).nearest(xy)
    for g, w in zip(got, _brute(segments, xy)):
        np.testing.assert_array_equal(g, w)


def test_serpentine_has_the_segments_it_says_and_the_bench_reports_per_simulated_second() -> None:
    program = parse_program(serpentine_program(40), "s.ngc")
    cutting = [m for m in program.moves if m.laser_on]
    assert len(cutting) == 40 and sum(isinstance(m.segment, Arc) for m in cutting) == 20
    assert all(math.isclose(m.feed_m_s, 0.35) for m in cutting)
    result = bench_score(n_segments=12, repeats=1)
    assert result["segments"] == 12 and result["score_s_per_simulated_s"] > 0.0
