"""Exact path geometry: straight lines and circular (helical) arcs, parameterised by arc length s.

Shared by the trajectory planner (points, tangents and curvature along the path) and by scoring
(distance in the XY plane from measured points to the programmed geometry, DESIGN §9). ROS-free, SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# (first, second, normal) axis indices of the G17 (XY), G18 (ZX) and G19 (YZ) arc planes.
PLANE_AXES: dict[int, tuple[int, int, int]] = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}


@dataclass(slots=True)
class Line:
    """Straight move from `start` to `end` (3-vectors, m). Segments are not to be changed once made (not frozen:
    a frozen dataclass costs 4 times as much to make, and a long program makes one per move)."""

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
        return self.nearest_xy(xy)[0]

    def nearest_xy(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """XY distance d and arc length s of the nearest point in the XY plane, for points xy (..., 2).

        s = L·clip(((q − a)·(b − a)) / |b − a|², 0, 1) with a, b the XY ends; s = 0 on a vertical line.
        """
        xy = np.asarray(xy, dtype=float)
        a, b = self.start[:2], self.end[:2]
        ab = b - a
        denom = float(ab @ ab)
        rel = xy - a
        if denom == 0.0:
            return np.hypot(rel[..., 0], rel[..., 1]), np.zeros(xy.shape[:-1])
        u = np.clip(rel @ ab / denom, 0.0, 1.0)
        return np.hypot(rel[..., 0] - u * ab[0], rel[..., 1] - u * ab[1]), u * self.length


@dataclass(slots=True)
class Arc:
    """Circular arc in plane `plane` (17, 18, 19), optionally helical along the plane normal.

    `center` is a 3-vector whose normal component is ignored; the arc starts at angle `start_angle_rad`
    (measured in the plane from its first axis toward its second), turns by `sweep_rad` (positive =
    counter-clockwise seen from +normal, i.e. G3 in G17) and moves along the normal from `normal_start_m`
    to `normal_end_m`. Not to be changed once made (as Line).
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
        i, j, _ = self._axes
        phi = self._angle(s)
        dphi_ds = self.sweep_rad / self.length
        out = np.zeros(s.shape + (3,))
        out[..., i] = -self.radius_m * np.cos(phi) * dphi_ds**2
        out[..., j] = -self.radius_m * np.sin(phi) * dphi_ds**2
        return out

    def distance_xy(self, xy: np.ndarray) -> np.ndarray:
        return self.nearest_xy(xy)[0]

    def nearest_xy(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """XY distance d and arc length s of the nearest point in the XY plane, for points xy (..., 2).

        G17: with the angle φ of q − c, u = ((φ − φ0)·sign(sweep) mod 2π) / |sweep|; for u <= 1 the
        nearest point is radial (d = | |q − c| − R |, s = u·L), otherwise it is the nearer end.
        G18/G19 (the XY projection is not a circle): nearest of a grid, refined by Newton steps on
        f(s) = |q(s) − q|².
        """
        xy = np.asarray(xy, dtype=float)
        if self.plane != 17:
            return self._nearest_xy_refined(xy)
        x, y = xy[..., 0] - self.center[0], xy[..., 1] - self.center[1]
        r = np.hypot(x, y)
        phi = np.arctan2(y, x)
        u = np.mod((phi - self.start_angle_rad) * np.sign(self.sweep_rad), 2 * np.pi) / abs(self.sweep_rad)
        (x0, y0), (x1, y1) = self.point(np.array([0.0, self.length]))[:, :2] - self.center[:2]
        d_start, d_end = np.hypot(x - x0, y - y0), np.hypot(x - x1, y - y1)
        inside = u <= 1.0
        d = np.where(inside, np.abs(r - self.radius_m), np.minimum(d_start, d_end))
        s = np.where(inside, u * self.length, np.where(d_start <= d_end, 0.0, self.length))
        return d, s

    def _nearest_xy_refined(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        flat = xy.reshape(-1, 2)
        n_grid = 65
        grid = np.linspace(0.0, self.length, n_grid)
        pts = self.point(grid)[:, :2]
        j = np.argmin(np.linalg.norm(flat[:, None, :] - pts[None, :, :], axis=-1), axis=1)
        lo, hi = grid[np.maximum(j - 1, 0)], grid[np.minimum(j + 1, n_grid - 1)]
        s = grid[j]
        for _ in range(8):  # Newton on f'(s) = 2 (q(s) − q)·q'(s) = 0, f'' = 2 (|q'|² + (q(s) − q)·q'')
            e = self.point(s)[:, :2] - flat
            t, k = self.tangent(s)[:, :2], self.curvature(s)[:, :2]
            f1 = np.einsum("ij,ij->i", e, t)
            f2 = np.einsum("ij,ij->i", t, t) + np.einsum("ij,ij->i", e, k)
            s = np.clip(np.where(f2 > 0, s - f1 / np.where(f2 > 0, f2, 1.0), s), lo, hi)
        d = np.linalg.norm(self.point(s)[:, :2] - flat, axis=-1)
        return d.reshape(xy.shape[:-1]), s.reshape(xy.shape[:-1])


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
