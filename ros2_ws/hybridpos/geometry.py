"""Exact path geometry: straight lines and circular (helical) arcs, parameterised by arc length s.

Shared by the trajectory planner (points, tangents and curvature along the path) and by scoring
(distance in the XY plane from measured points to the programmed geometry, DESIGN §9). ROS-free, SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# (first, second, normal) axis indices of the G17 (XY), G18 (ZX) and G19 (YZ) arc planes.
PLANE_AXES: dict[int, tuple[int, int, int]] = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}


@dataclass(frozen=True)
class Line:
    """Straight move from `start` to `end` (3-vectors, m)."""

    start: np.ndarray
    end: np.ndarray

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    def _direction(self) -> np.ndarray:
        length = self.length
        return (self.end - self.start) / length if length > 0 else np.zeros(3)

    def point(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        return self.start + np.multiply.outer(s, self._direction())

    def tangent(self, s: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self._direction(), np.shape(s) + (3,)).copy()

    def curvature(self, s: np.ndarray) -> np.ndarray:
        """dT/ds: zero on a line."""
        return np.zeros(np.shape(s) + (3,))

    def distance_xy(self, xy: np.ndarray) -> np.ndarray:
        a, b = self.start[:2], self.end[:2]
        ab = b - a
        denom = float(ab @ ab)
        if denom == 0.0:
            return np.linalg.norm(xy - a, axis=-1)
        u = np.clip((xy - a) @ ab / denom, 0.0, 1.0)
        return np.linalg.norm(xy - (a + np.multiply.outer(u, ab)), axis=-1)


@dataclass(frozen=True)
class Arc:
    """Circular arc in plane `plane` (17, 18, 19), optionally helical along the plane normal.

    `center` is a 3-vector whose normal component is ignored; the arc starts at angle `start_angle_rad`
    (measured in the plane from its first axis toward its second), turns by `sweep_rad` (positive =
    counter-clockwise seen from +normal, i.e. G3 in G17) and moves along the normal from `normal_start_m`
    to `normal_end_m`.
    """

    center: np.ndarray
    radius_m: float
    start_angle_rad: float
    sweep_rad: float
    normal_start_m: float
    normal_end_m: float
    plane: int = 17

    @property
    def _axes(self) -> tuple[int, int, int]:
        return PLANE_AXES[self.plane]

    @property
    def _planar_length(self) -> float:
        return abs(self.sweep_rad) * self.radius_m

    @property
    def length(self) -> float:
        return float(np.hypot(self._planar_length, self.normal_end_m - self.normal_start_m))

    def _angle(self, s: np.ndarray) -> np.ndarray:
        return self.start_angle_rad + self.sweep_rad * np.asarray(s, dtype=float) / self.length

    def point(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        i, j, k = self._axes
        phi = self._angle(s)
        out = np.empty(s.shape + (3,))
        out[..., i] = self.center[i] + self.radius_m * np.cos(phi)
        out[..., j] = self.center[j] + self.radius_m * np.sin(phi)
        out[..., k] = self.normal_start_m + (self.normal_end_m - self.normal_start_m) * s / self.length
        return out

    def tangent(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        i, j, k = self._axes
        phi = self._angle(s)
        dphi_ds = self.sweep_rad / self.length
        out = np.empty(s.shape + (3,))
        out[..., i] = -self.radius_m * np.sin(phi) * dphi_ds
        out[..., j] = self.radius_m * np.cos(phi) * dphi_ds
        out[..., k] = (self.normal_end_m - self.normal_start_m) / self.length
        return out

    def curvature(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        i, j, k = self._axes
        phi = self._angle(s)
        dphi_ds = self.sweep_rad / self.length
        out = np.zeros(s.shape + (3,))
        out[..., i] = -self.radius_m * np.cos(phi) * dphi_ds**2
        out[..., j] = -self.radius_m * np.sin(phi) * dphi_ds**2
        return out

    def distance_xy(self, xy: np.ndarray) -> np.ndarray:
        if self.plane != 17:  # the XY projection is not a circle: measure against a fine polyline
            s = np.linspace(0.0, self.length, max(2, int(self.length / 1e-6) + 1))
            pts = self.point(s)
            return np.min([Line(a, b).distance_xy(xy) for a, b in zip(pts[:-1], pts[1:])], axis=0)
        rel = xy - self.center[:2]
        r = np.linalg.norm(rel, axis=-1)
        phi = np.arctan2(rel[..., 1], rel[..., 0])
        # fraction of the sweep at which the point's angle lies; inside [0, 1] the radial distance counts
        u = np.mod((phi - self.start_angle_rad) * np.sign(self.sweep_rad), 2 * np.pi) / abs(self.sweep_rad)
        radial = np.abs(r - self.radius_m)
        ends = self.point(np.array([0.0, self.length]))[:, :2]
        to_ends = np.minimum(np.linalg.norm(xy - ends[0], axis=-1), np.linalg.norm(xy - ends[1], axis=-1))
        return np.where(u <= 1.0, radial, to_ends)


Segment = Line | Arc


def start_point(seg: Segment) -> np.ndarray:
    return seg.point(np.array(0.0))


def end_point(seg: Segment) -> np.ndarray:
    return seg.point(np.array(seg.length))


def start_tangent(seg: Segment) -> np.ndarray:
    return seg.tangent(np.array(0.0))


def end_tangent(seg: Segment) -> np.ndarray:
    return seg.tangent(np.array(seg.length))


def junction_angle_rad(a: Segment, b: Segment) -> float:
    """Angle between the end tangent of `a` and the start tangent of `b`."""
    ta, tb = end_tangent(a), start_tangent(b)
    return float(np.arccos(np.clip(ta @ tb / (np.linalg.norm(ta) * np.linalg.norm(tb)), -1.0, 1.0)))
