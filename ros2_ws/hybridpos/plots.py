"""Plots of one run (`hybridpos plot BAG`, DESIGN §7) and the drawing style shared with the paper study.

Paper style (seed Figs. 12–17): programmed path black dotted, machine dashed (tcp_true: the structure
without scanner deflection), TCP solid (tcp_actual); positions in mm. A run gives four PNGs:
  path    the cut in XY, a zoom on the largest machine error (mm scale) and one on the largest TCP error;
  error   contour error over time (XY distance to the programmed geometry, DESIGN §9) of TCP and machine;
  scanner deflection per axis against time with its field limits ±h;
  speed   path speed of TCP, machine and setpoint: polyline length of the fine samples within t ± W/2
          over W = 1 ms (hybridpos.scoring's definition).
Only the samples in the cutting window (hybridpos.scoring.cutting_window_ns) are drawn: rapids to and
from the cut are left out.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from hybridpos.contract import NS_PER_S
from hybridpos.geometry import Segment
from hybridpos.recording import FineSeries, Recording
from hybridpos.scoring import (
    SPEED_WINDOW_S,
    attached_cutting_moves,
    attached_field_half_width_m,
    cutting_window_ns,
)

PROGRAMMED: dict[str, Any] = {"color": "black", "linestyle": ":", "linewidth": 1.4, "label": "programmed"}
MACHINE: dict[str, Any] = {"color": "tab:red", "linestyle": "--", "linewidth": 1.1, "label": "machine (tcp_true)"}
TCP: dict[str, Any] = {"color": "tab:blue", "linestyle": "-", "linewidth": 1.1, "label": "TCP (tcp_actual)"}
MM, UM = 1e3, 1e6
DPI = 130


def error_text(value_m: float) -> str:
    """An error as text: µm below 1 mm, else mm."""
    return f"{value_m * UM:.1f} µm" if value_m < 1e-3 else f"{value_m * MM:.2f} mm"


def sample_path_m(segments: Sequence[Segment], step_m: float = 2e-5) -> np.ndarray:
    """Points (N, 3) along the segments every ≈ step_m of arc length, ends included."""
    parts = [seg.point(np.linspace(0.0, seg.length, max(2, int(np.ceil(seg.length / step_m)) + 1)))
             for seg in segments]
    return np.vstack(parts)


def contour_error_m(segments: Sequence[Segment], points_m: np.ndarray) -> np.ndarray:
    """XY distance of every point (N, 3) to the nearest segment (DESIGN §9)."""
    return np.min([seg.distance_xy(points_m[:, :2]) for seg in segments], axis=0)


def path_speed_m_s(fine: FineSeries, window_s: float = SPEED_WINDOW_S) -> np.ndarray:
    """Polyline length of the XY samples within t ± W/2, divided by W (ends: the window clipped to the data)."""
    t = fine.times_ns / NS_PER_S
    length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(fine.points_m[:, :2], axis=0), axis=1))])
    lo, hi = np.maximum(t - window_s / 2, t[0]), np.minimum(t + window_s / 2, t[-1])
    span = np.maximum(hi - lo, 1e-12)
    return (np.interp(hi, t, length) - np.interp(lo, t, length)) / span


def window_mm(center_mm: np.ndarray, half_mm: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Square (xlim, ylim) around a point."""
    x, y = float(center_mm[0]), float(center_mm[1])
    return (x - half_mm, x + half_mm), (y - half_mm, y + half_mm)


def draw_paths(ax: Axes, programmed_m: np.ndarray, curves: Sequence[tuple[np.ndarray, dict[str, Any]]], *,
               limits: tuple[tuple[float, float], tuple[float, float]] | None = None, title: str = "",
               legend: bool = True) -> None:
    """XY paths in mm, paper style: the programmed path first, then each (points (N, ≥2) in m, style)."""
    ax.plot(programmed_m[:, 0] * MM, programmed_m[:, 1] * MM, **PROGRAMMED)
    for points, style in curves:
        ax.plot(points[:, 0] * MM, points[:, 1] * MM, **style)
    if limits is not None:
        ax.set_xlim(*limits[0])
        ax.set_ylim(*limits[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.grid(True, linewidth=0.3)
    if title:
        ax.set_title(title, fontsize=9)
    if legend:
        ax.legend(fontsize=7, loc="best")


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def _cutting(fine: FineSeries, window_ns: tuple[int, int]) -> FineSeries:
    sel = (fine.times_ns >= window_ns[0]) & (fine.times_ns <= window_ns[1])
    return FineSeries(fine.times_ns[sel], fine.points_m[sel])


def plot_recording(recording: Recording, out_dir: Path, stem: str) -> list[Path]:
    """The four PNGs of one run (module doc) as out_dir/<stem>_{path,error,scanner,speed}.png."""
    segments, _, _ = attached_cutting_moves(recording)
    field_m = np.array(attached_field_half_width_m(recording))
    window = cutting_window_ns(recording.setpoint, recording.control_period_ns, segments)
    actual, true = _cutting(recording.tcp_actual, window), _cutting(recording.tcp_true, window)
    err_a, err_t = contour_error_m(segments, actual.points_m), contour_error_m(segments, true.points_m)
    programmed = sample_path_m(segments)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = recording.program_name or stem
    strategy = recording.metadata.get("strategy", "?")
    return [_path_png(out_dir / f"{stem}_path.png", name, strategy, programmed, actual, true, err_a, err_t),
            _error_png(out_dir / f"{stem}_error.png", name, strategy, actual, true, err_a, err_t),
            _scanner_png(out_dir / f"{stem}_scanner.png", name, recording, window, field_m),
            _speed_png(out_dir / f"{stem}_speed.png", name, recording, actual, true, window)]


def _path_png(path: Path, name: str, strategy: str, programmed: np.ndarray, actual: FineSeries, true: FineSeries,
              err_a: np.ndarray, err_t: np.ndarray) -> Path:
    extent = np.ptp(programmed[:, :2], axis=0) + 0.01  # 5 mm around the cut
    top_in = float(np.clip(13.0 * extent[1] / extent[0], 2.0, 7.0))
    fig = Figure(figsize=(14, top_in + 6.5), layout="constrained")
    grid = fig.add_gridspec(2, 2, height_ratios=(top_in, 5.5))
    axes = [fig.add_subplot(grid[0, :]), fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])]
    curves = [(true.points_m, MACHINE), (actual.points_m, TCP)]
    draw_paths(axes[0], programmed, curves, title=f"{name}, {strategy}: the cut")
    i_t, i_a = int(np.argmax(err_t)), int(np.argmax(err_a))
    half_t = max(1.0, 2.0 * err_t[i_t] * MM)
    draw_paths(axes[1], programmed, curves, limits=window_mm(true.points_m[i_t] * MM, half_t), legend=False,
               title=f"zoom on the largest machine error: {err_t[i_t] * MM:.3f} mm at "
                     f"t = {true.times_ns[i_t] / NS_PER_S:.3f} s")
    half_a = max(0.02, 5.0 * err_a[i_a] * MM)
    draw_paths(axes[2], programmed, curves, limits=window_mm(actual.points_m[i_a] * MM, half_a), legend=False,
               title=f"zoom on the largest TCP error: {err_a[i_a] * UM:.1f} µm at "
                     f"t = {actual.times_ns[i_a] / NS_PER_S:.3f} s")
    return _save(fig, path)


def _error_png(path: Path, name: str, strategy: str, actual: FineSeries, true: FineSeries, err_a: np.ndarray,
               err_t: np.ndarray) -> Path:
    fig = Figure(figsize=(10, 6), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(actual.times_ns / NS_PER_S, err_a * UM, color=TCP["color"], linewidth=0.9)
    top.set_ylabel("TCP contour error [µm]")
    top.set_title(f"{name}, {strategy}: contour error over the cut (max TCP {err_a.max() * UM:.1f} µm, "
                  f"machine {err_t.max() * MM:.3f} mm)", fontsize=9)
    bottom.plot(true.times_ns / NS_PER_S, err_t * MM, color=MACHINE["color"], linestyle="--", linewidth=0.9)
    bottom.set_ylabel("machine contour error [mm]")
    bottom.set_xlabel("t [s]")
    for ax in (top, bottom):
        ax.grid(True, linewidth=0.3)
    return _save(fig, path)


def _scanner_png(path: Path, name: str, recording: Recording, window: tuple[int, int], field_m: np.ndarray) -> Path:
    state, command = recording.scanner_state, recording.scanner_command
    sel = (state.stamps_ns >= window[0]) & (state.stamps_ns <= window[1])
    t_s = state.stamps_ns[sel] / NS_PER_S
    t_cmd = (command.stamps_ns / NS_PER_S)[(command.stamps_ns >= window[0]) & (command.stamps_ns <= window[1])]
    cmd = command.p0[(command.stamps_ns >= window[0]) & (command.stamps_ns <= window[1])]
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t_cmd, cmd[:, j] * MM, color="0.6", linewidth=0.8, label="command")
        ax.plot(t_s, state.values[sel, j] * MM, color=TCP["color"], linewidth=1.0, label="realised")
        for sign in (-1, 1):
            ax.axhline(sign * field_m[j] * MM, color="black", linestyle="--", linewidth=0.8,
                       label="field limit" if sign > 0 else None)
        ax.set_ylabel(f"scan_{'xyz'[j]} [mm]")
        ax.grid(True, linewidth=0.3)
    axes[0].set_title(f"{name}: scanner deflection within its field (±{field_m[0] * MM:g}, "
                      f"±{field_m[1] * MM:g}, ±{field_m[2] * MM:g} mm)", fontsize=9)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    return _save(fig, path)


def _speed_png(path: Path, name: str, recording: Recording, actual: FineSeries, true: FineSeries,
               window: tuple[int, int]) -> Path:
    sp = recording.setpoint
    sel = (sp.stamps_ns >= window[0]) & (sp.stamps_ns <= window[1])
    m_min = 60.0
    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax = fig.subplots()
    ax.plot(sp.stamps_ns[sel] / NS_PER_S, np.linalg.norm(sp.v0[sel, :2], axis=1) * m_min, color="black",
            linestyle=":", linewidth=1.4, label="setpoint")
    ax.plot(true.times_ns / NS_PER_S, path_speed_m_s(true) * m_min, color=MACHINE["color"], linestyle="--",
            linewidth=0.9, label="machine (tcp_true)")
    ax.plot(actual.times_ns / NS_PER_S, path_speed_m_s(actual) * m_min, color=TCP["color"], linewidth=0.9,
            label="TCP")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("path speed [m/min]")
    ax.set_title(f"{name}: path speed (XY polyline over {SPEED_WINDOW_S * 1e3:g} ms windows)", fontsize=9)
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)
