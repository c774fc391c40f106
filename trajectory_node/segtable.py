"""Many path segments as arrays, so that points, tangents and curvature evaluate without a Python loop.

The formulas are those of hybridpos.geometry (a test checks them against Line/Arc point, tangent and
curvature), written once for both kinds: with u the arc length inside segment n,
    φ = φ0 + ω·u
    p(u) = c + r·(cos φ·e1 + sin φ·e2) + u·d
    T(u) = dp/du  = r·ω·(−sin φ·e1 + cos φ·e2) + d
    K(u) = dT/du  = −r·ω²·(cos φ·e1 + sin φ·e2)
A line has r = 0 and d its unit direction; an arc has e1, e2 the unit vectors of its plane's first and
second axis, ω = sweep/L, d the helical rise per unit length along the plane normal, and c its centre
with the normal coordinate at the start.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import chain

import numpy as np

from hybridpos.geometry import PLANE_AXES, Arc, Line, Segment

_ARRAYS = ("c", "e1", "e2", "d", "r", "phi0", "omega", "length", "s0", "curvature_magnitude")


class SegmentTable:
    """Segments laid end to end along one arc-length coordinate s (segment n covers [s0[n], s0[n] + L[n]])."""

    def __init__(self, segments: Sequence[Segment], s_start_m: float = 0.0) -> None:
        """`s_start_m`: s at the start of the first segment (a table of a stretch of a longer path)."""
        n = len(segments)
        self.segments = tuple(segments)
        self.c, self.e1, self.e2, self.d = (np.zeros((n, 3)) for _ in range(4))
        self.r, self.phi0, self.omega, self.length = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        lines: list[int] = []
        arcs: list[int] = []
        line_segments: list[Line] = []
        arc_segments: list[Arc] = []
        for i, seg in enumerate(segments):
            if isinstance(seg, Arc):
                arcs.append(i)
                arc_segments.append(seg)
            else:
                lines.append(i)
                line_segments.append(seg)
        if lines:
            start = np.concatenate([seg.start for seg in line_segments]).reshape(-1, 3)
            delta = np.concatenate([seg.end for seg in line_segments]).reshape(-1, 3) - start
            self.length[lines] = np.linalg.norm(delta, axis=1)
            self.c[lines] = start
            self.d[lines] = delta / self.length[lines, None]
        if arcs:
            params = np.array([(seg.radius_m, seg.start_angle_rad, seg.sweep_rad, seg.normal_start_m,
                                seg.normal_end_m, *PLANE_AXES[seg.plane]) for seg in arc_segments])
            r, phi0, sweep, n0, n1 = params[:, :5].T
            i, j, k = params[:, 5:].astype(int).T
            rows = np.arange(len(arcs))
            length = np.hypot(np.abs(sweep) * r, n1 - n0)
            c = np.concatenate([seg.center for seg in arc_segments]).reshape(-1, 3).astype(np.float64, copy=False)
            c[rows, k] = n0
            e1, e2, d = np.zeros((len(arcs), 3)), np.zeros((len(arcs), 3)), np.zeros((len(arcs), 3))
            e1[rows, i], e2[rows, j], d[rows, k] = 1.0, 1.0, (n1 - n0) / length
            self.c[arcs], self.e1[arcs], self.e2[arcs], self.d[arcs] = c, e1, e2, d
            self.r[arcs], self.phi0[arcs], self.omega[arcs], self.length[arcs] = r, phi0, sweep / length, length
        self.s0 = np.cumsum(np.concatenate(([s_start_m], self.length[:-1]))) if n else np.zeros(0)
        self.s_end_m = float(self.s0[-1] + self.length[-1]) if n else s_start_m
        self.curvature_magnitude = self.r * self.omega**2
        self._derived()

    def _derived(self) -> None:
        # for the compiled scalar path (trajectory_node.sample_kernel): one packed row per segment
        self.packed = np.hstack((self.c, self.e1, self.e2, self.d, self.r[:, None], self.phi0[:, None],
                                  self.omega[:, None]))
        self.s0_list = self.s0.tolist()

    @classmethod
    def join(cls, tables: Sequence[SegmentTable], start: int = 0, stop: int | None = None) -> SegmentTable:
        """Segments start..stop of consecutive tables as one table (the same numbers); at least one segment."""
        out = cls.__new__(cls)
        out.segments = tuple(chain.from_iterable(t.segments for t in tables))[start:stop]
        for name in _ARRAYS:
            setattr(out, name, np.concatenate([getattr(t, name) for t in tables])[start:stop])
        out.s_end_m = float(out.s0[-1] + out.length[-1])
        out._derived()
        return out

    def evaluate(self, seg: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p, T, K at arc length u inside segments seg (arrays of equal shape); each (..., 3)."""
        phi = self.phi0[seg] + self.omega[seg] * u
        cos, sin = np.cos(phi)[..., None], np.sin(phi)[..., None]
        r, w = self.r[seg][..., None], self.omega[seg][..., None]
        e1, e2, d = self.e1[seg], self.e2[seg], self.d[seg]
        radial = cos * e1 + sin * e2
        p = self.c[seg] + r * radial + u[..., None] * d
        t = r * w * (cos * e2 - sin * e1) + d
        k = -r * w * w * radial
        return p, t, k

    def start_tangents(self) -> np.ndarray:
        return self.evaluate(np.arange(len(self.length)), np.zeros(len(self.length)))[1]

    def end_tangents(self) -> np.ndarray:
        return self.evaluate(np.arange(len(self.length)), self.length.copy())[1]

    def points(self, spacing_m: float, with_end: bool = True) -> np.ndarray:
        """(m, 3) points along all segments, at most `spacing_m` apart, both ends of every segment included
        (the last one's end only `with_end`)."""
        n = np.maximum(np.ceil(self.length / spacing_m).astype(int), 1)
        seg = np.repeat(np.arange(len(n)), n)
        first = np.repeat(np.cumsum(n) - n, n)
        u = (np.arange(int(n.sum())) - first) * (self.length[seg] / n[seg])
        p = self.evaluate(seg, u)[0]
        if not with_end:
            return p
        end = self.evaluate(np.array([len(n) - 1]), self.length[-1:])[0]
        return np.concatenate((p, end))
