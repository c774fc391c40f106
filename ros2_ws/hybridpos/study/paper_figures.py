"""The PNGs of `hybridpos study paper` (reports/paper/), in the paper's style (hybridpos.plots).

Each trajectory figure has one panel per case, zoomed on the corner (or the mousehole's notch), with the
programmed path dotted black, the machine (tcp_true) dashed and the TCP solid, in mm; a second row gives
the TCP contour error on a log scale, because at the paper's mm scale a µm error is not visible.
Table 1 is drawn as the Stribeck curve of Eq. (4) with the paper's and our measured forces (the paper's Fig. 6).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from hybridpos.config import MachineConfig
from hybridpos.plots import DPI, MACHINE, MM, TCP, UM, contour_error_m, draw_paths, error_text, sample_path_m
from hybridpos.study.cases import (
    CUTOFFS_HZ,
    FEEDS_M_MIN,
    M_MIN,
    RADII_MM,
    TABLE_1,
    Case,
    CaseResult,
    StudyResult,
    case_program,
)
from sim_node.friction import stribeck_force_n

Limits = tuple[tuple[float, float], tuple[float, float]]
SPLIT_COLOR, KALMAN_COLOR, CURRENT_COLOR = "goldenrod", "tab:blue", "tab:green"
PANEL_LABELS = {"radius_mm": "r [mm]", "cutoff_frequency_hz": "cut-off [Hz]", "feed_m_min": "feed [m/min]"}


def corner_limits(radius_mm: float, margin_mm: float) -> Limits:
    """Zoom on the right-angle corner (its sharp corner point at the origin): the arc and `margin_mm` around."""
    return (-radius_mm - margin_mm, margin_mm), (-margin_mm, radius_mm + margin_mm)


def _margin_mm(results: Sequence[CaseResult]) -> float:
    """Room for the machine line next to the corner: twice its largest error, at least 3 mm."""
    return max(3.0, 2.0 * max(r.max_true_m for r in results) * MM)


def _programmed_m(case: Case, config: MachineConfig) -> np.ndarray:
    return sample_path_m(case_program(case, config).cutting_segments())


def _trajectory_panel(ax: Axes, result: CaseResult, config: MachineConfig, title: str, limits: Limits | None,
                      legend: bool) -> None:
    text = (f"{title}\nTCP max {error_text(result.max_m)}, machine max {error_text(result.max_true_m)}"
            + (f"\nscanner saturated {result.saturation_s * 1e3:.0f} ms" if result.saturation_s > 0 else ""))
    draw_paths(ax, _programmed_m(result.case, config), [(result.tcp_true_m, MACHINE), (result.tcp_actual_m, TCP)],
               limits=limits, title=text, legend=legend)


def _error_panel(ax: Axes, curves: Sequence[tuple[CaseResult, dict[str, Any]]], config: MachineConfig,
                 along: str) -> None:
    """TCP contour error (µm, log) against x (mm) or against time from the start of the cut (s)."""
    for result, style in curves:
        err = contour_error_m(case_program(result.case, config).cutting_segments(), result.tcp_actual_m)
        x = result.tcp_actual_m[:, 0] * MM if along == "x" else result.t_s - result.t_s[0]
        ax.semilogy(x, np.maximum(err * UM, 1e-2), **style)
    ax.set_xlabel("x [mm]" if along == "x" else "t from the start of the cut [s]")
    ax.set_ylabel("TCP contour error [µm]")
    ax.grid(True, which="both", linewidth=0.3)
    ax.legend(fontsize=7)


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def _panels(path: Path, title: str, results: Sequence[tuple[CaseResult, str]], config: MachineConfig) -> Path:
    """One column per corner case: the zoomed trajectories and, below, the TCP contour error over time."""
    fig = Figure(figsize=(4.2 * len(results), 8.0), layout="constrained")
    axes = fig.subplots(2, len(results), height_ratios=(3, 1.4), squeeze=False)
    margin = _margin_mm([r for r, _ in results])
    for j, (result, label) in enumerate(results):
        assert result.case.radius_mm is not None
        _trajectory_panel(axes[0, j], result, config, label, corner_limits(result.case.radius_mm, margin), j == 0)
        _error_panel(axes[1, j], [(result, {"color": TCP["color"], "linewidth": 0.9, "label": "TCP"})], config,
                     along="t")
    fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def _find(results: dict[str, CaseResult], cases: Sequence[Case]) -> list[CaseResult] | None:
    found = [results.get(c.key) for c in cases]
    return None if any(r is None for r in found) else found  # type: ignore[return-value]


def friction_figure(study: StudyResult, config: MachineConfig, path: Path) -> Path:
    v_m_min = np.linspace(0.0, 70.0, 701)
    curve = stribeck_force_n(np.maximum(v_m_min, 1e-9) * M_MIN, config.plant.friction.x)
    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.subplots()
    ax.plot(v_m_min, curve, color="black", linewidth=1.2, label="Eq. (4) with Table 2 (the plant's friction)")
    ax.plot(*zip(*TABLE_1), "s", color="black", markerfacecolor="none", markersize=8, label="paper, Table 1")
    if study.friction:
        ax.plot([p.speed_m_min for p in study.friction], [p.force_n for p in study.friction], "x", color="tab:red",
                markersize=9, markeredgewidth=2, label="measured on the plant (breakaway ramp, constant speed)")
    ax.set_xlabel("velocity [m/min]")
    ax.set_ylabel("friction force [N]")
    ax.set_title("Table 1: guide friction of the X axis (Stribeck curve, seed Fig. 6)", fontsize=10)
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return _save(fig, path)


def _mousehole_figure(path: Path, title: str, lines: Sequence[tuple[CaseResult, str, str, str | None]],
                      config: MachineConfig, limits: Limits) -> Path:
    """Mousehole: (result, label, colour, machine linestyle or None: not drawn) per strategy."""
    (x0, x1), (y0, y1) = limits
    fig = Figure(figsize=(12, 3.5 + 11.0 * (y1 - y0) / (x1 - x0)), layout="constrained")
    top, bottom = fig.subplots(2, 1, height_ratios=(11.0 * (y1 - y0) / (x1 - x0), 3.0))
    curves = []
    for result, label, color, machine_style in lines:
        if machine_style is not None:
            curves.append((result.tcp_true_m, {
                "color": color if machine_style != "-." else MACHINE["color"], "linestyle": machine_style,
                "linewidth": 1.0, "label": f"{'machine (tcp_true), the same for both' if machine_style == '-.' else label + ': machine (tcp_true)'}, "
                         f"max {error_text(result.max_true_m)}"}))
        curves.append((result.tcp_actual_m, {"color": color, "linestyle": "-", "linewidth": 1.2,
                                             "label": f"{label}: TCP, max {error_text(result.max_m)}"}))
    draw_paths(top, _programmed_m(lines[0][0].case, config), curves, limits=limits, title=title)
    _error_panel(bottom, [(r, {"color": c, "linewidth": 0.9, "label": f"{label}: TCP"}) for r, label, c, _ in lines],
                 config, along="x")
    bottom.set_xlim(*limits[0])
    return _save(fig, path)


def write_figures(study: StudyResult, config: MachineConfig, out_dir: Path) -> list[Path]:
    """Every figure whose cases were run (a reduced study draws fewer), and Table 1's curve."""
    res = study.results
    files = [friction_figure(study, config, out_dir / "table1_friction.png")]

    def corners(figure: str, strategy: str, values: Sequence[float], attr: str, name: str, title: str,
                **fixed: Any) -> None:
        cases = [Case(figure, "corner", strategy, **{**fixed, attr: v}) for v in values]
        found = _find(res, cases)
        if found is not None:
            labels = [f"{PANEL_LABELS[attr]} = {v:g}" for v in values]
            files.append(_panels(out_dir / name, title, list(zip(found, labels)), config))

    corners("12", "frequency_split", RADII_MM, "radius_mm", "fig12_split_radii.png",
            "Fig. 12: frequency separation, cut-off 3 Hz, corner radii 2–20 mm at 21 m/min")
    corners("13", "frequency_split", CUTOFFS_HZ, "cutoff_frequency_hz", "fig13_split_cutoffs.png",
            "Fig. 13: frequency separation with cut-offs 1, 3, 10 Hz, r = 18 mm at 21 m/min", radius_mm=18.0)
    corners("14", "kalman_acc", RADII_MM, "radius_mm", "fig14_kalman_radii.png",
            "Fig. 14: error estimation (Kalman, accelerometer), corner radii 2–20 mm at 21 m/min")
    corners("15", "kalman_acc", FEEDS_M_MIN, "feed_m_min", "fig15_kalman_feeds.png",
            "Fig. 15: error estimation (Kalman, accelerometer), r = 18 mm at 21–50 m/min", radius_mm=18.0)
    split, acc, current = (res.get(Case("16", "mousehole", s).key)
                           for s in ("frequency_split", "kalman_acc", "kalman_current"))
    if split is not None and acc is not None:
        files.append(_mousehole_figure(
            out_dir / "fig16_mousehole_split_vs_kalman.png",
            "Fig. 16: mousehole (R18, r9) at 21 m/min: frequency separation 3 Hz against Kalman (accelerometer)",
            [(split, "frequency split 3 Hz", SPLIT_COLOR, "--"), (acc, "Kalman acc", KALMAN_COLOR, ":")], config,
            ((-85.0, 85.0), (-30.0, 8.0))))
    if acc is not None and current is not None:
        files.append(_mousehole_figure(
            out_dir / "fig17_mousehole_acc_vs_current.png",
            "Fig. 17: mousehole R18 section at 21 m/min: Kalman with the accelerometer against the drive current",
            [(acc, "Kalman acc", KALMAN_COLOR, "-."), (current, "Kalman current", CURRENT_COLOR, None)], config,
            ((-22.0, 22.0), (-21.0, 3.0))))
    return files
