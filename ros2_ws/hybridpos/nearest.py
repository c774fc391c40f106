"""The nearest of many path segments to many points in the XY plane, in time linear in points + segments.

Exact, not approximate: the result is that of evaluating every segment for every point (Line/Arc.nearest_xy,
the lowest index among equal distances), found with a k-d tree (scipy's cKDTree) of points sampled along
the segments. Every point of a segment lies within h/2 along it, so within h/2 in XY, of one of its
samples (h = its sample spacing); the nearest sample to a query point q is at XY distance D from q, which
bounds the true minimum. A segment at distance <= D therefore has a sample within D + h/2 of q: only the
segments owning a sample in that disc are evaluated exactly. The k nearest samples usually cover the disc;
the points where they do not get a ball query.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from hybridpos.geometry import Segment

SAMPLE_SPACING_M = 1e-3
NEIGHBOURS = 6
MARGIN_M = 1e-9  # for the rounding of sampled points and distances (far below any tolerance of scoring)


class SegmentIndex:
    """A k-d tree of samples along `segments`, for `nearest`."""

    def __init__(self, segments: Sequence[Segment], spacing_m: float = SAMPLE_SPACING_M) -> None:
        self.segments = segments
        lengths = np.array([seg.length for seg in segments])
        n = np.ceil(lengths / spacing_m).astype(int) + 1  # both ends included
        self.half_spacing_m = 0.5 * float(np.max(lengths / (n - 1)))
        samples = [seg.point(np.linspace(0.0, length, k))[:, :2] for seg, length, k in zip(segments, lengths, n)]
        self.owner = np.repeat(np.arange(len(segments)), n)
        self.tree = cKDTree(np.concatenate(samples))

    def candidates(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(point, segment) index pairs, each once: every segment that can be nearest to each point."""
        k = min(NEIGHBOURS, len(self.owner))
        dist, idx = self.tree.query(xy, k=k)
        dist, idx = dist.reshape(len(xy), k), idx.reshape(len(xy), k)
        radius = dist[:, 0] + self.half_spacing_m + MARGIN_M
        within = dist <= radius[:, None]
        n_seg = len(self.segments)
        owners = np.sort(np.where(within, self.owner[np.minimum(idx, len(self.owner) - 1)], n_seg), axis=1)
        keep = owners < n_seg
        keep[:, 1:] &= owners[:, 1:] != owners[:, :-1]  # a segment with several samples in the disc: once
        points, segs = [np.nonzero(keep)[0]], [owners[keep]]
        open_disc = np.flatnonzero(within[:, -1]) if k < len(self.owner) else np.zeros(0, dtype=int)
        if len(open_disc):  # the disc holds more than k samples: all of them, instead
            drop = np.isin(points[0], open_disc)
            points, segs = [points[0][~drop]], [segs[0][~drop]]
            found = self.tree.query_ball_point(xy[open_disc], radius[open_disc])
            counts = np.fromiter(map(len, found), dtype=int, count=len(found))
            flat = np.fromiter(itertools.chain.from_iterable(found), dtype=int, count=int(counts.sum()))
            key = np.unique(np.repeat(open_disc, counts) * n_seg + self.owner[flat])
            points.append(key // n_seg)
            segs.append(key % n_seg)
        return np.concatenate(points), np.concatenate(segs)

    def nearest(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """XY distance to the nearest segment, its index and the arc length on it, for points xy (N, 2)."""
        point, seg = self.candidates(xy)
        d, s = np.empty(len(point)), np.empty(len(point))
        order = np.argsort(seg, kind="stable")
        bounds = np.flatnonzero(np.diff(seg[order])) + 1
        for group in np.split(order, bounds):
            if len(group):
                d[group], s[group] = self.segments[int(seg[group[0]])].nearest_xy(xy[point[group]])
        best = np.lexsort((seg, d, point))  # by point, then distance, then the lower segment index
        first = best[np.flatnonzero(np.diff(np.concatenate(([-1], point[best]))))]
        return d[first], seg[first], s[first]
