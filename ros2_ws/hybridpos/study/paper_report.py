"""reports/paper/report.md of `hybridpos study paper`: every number the paper gives beside ours, per figure."""

from __future__ import annotations

import time
from pathlib import Path

from hybridpos.config import MachineConfig
from hybridpos.plots import MM, error_text
from hybridpos.study.cases import M_MIN, TABLE_1, Case, CaseResult, StudyResult
from sim_node.friction import stribeck_force_n

FIGURES = {
    "12": "Fig. 12 — frequency separation 3 Hz, corner radii at 21 m/min",
    "13": "Fig. 13 — frequency separation cut-offs, r = 18 mm at 21 m/min",
    "14": "Fig. 14 — Kalman (accelerometer), corner radii at 21 m/min",
    "15": "Fig. 15 — Kalman (accelerometer), r = 18 mm at rising feed",
    "16": "Fig. 16 — mousehole, frequency separation against Kalman",
    "17": "Fig. 17 — mousehole, Kalman with the accelerometer against the drive current",
}
IMAGES = {"12": "fig12_split_radii.png", "13": "fig13_split_cutoffs.png", "14": "fig14_kalman_radii.png",
          "15": "fig15_kalman_feeds.png", "16": "fig16_mousehole_split_vs_kalman.png",
          "17": "fig17_mousehole_acc_vs_current.png"}




def _get(study: StudyResult, case: Case) -> CaseResult | None:
    return study.results.get(case.key)


def side_by_side(study: StudyResult) -> list[tuple[str, str, str]]:
    """(quantity, paper, ours) for every number the paper reports, where the study ran the case."""
    rows: list[tuple[str, str, str]] = []
    split, acc, current = (_get(study, Case("16", "mousehole", s))
                           for s in ("frequency_split", "kalman_acc", "kalman_current"))
    if acc is not None:
        rows.append(("mousehole 21 m/min, uncompensated (machine, tcp_true), max contour error", "2.5 mm",
                     error_text(acc.max_true_m)))
    if split is not None:
        rows.append(("mousehole, frequency separation 3 Hz (order 1), max", "870 µm (Fig. 16)",
                     error_text(split.max_m)))
    if acc is not None:
        rows.append(("mousehole, Kalman with accelerometer, max", "60 µm (Fig. 16), 19 µm (Fig. 17)",
                     error_text(acc.max_m)))
    if current is not None:
        rows.append(("mousehole, Kalman with drive current, max", "190 µm (Fig. 17)", error_text(current.max_m)))
    if acc is not None and current is not None:
        rows.append(("current / accelerometer error ratio", "10 (Fig. 17)", f"{current.max_m / acc.max_m:.1f}"))
    measured = {p.speed_m_min: p.force_n for p in study.friction}
    for v, force in TABLE_1:
        if v in measured:
            rows.append((f"Table 1 friction at {v:g} m/min", f"{force:g} N", f"{measured[v]:.1f} N"))
    for r in (2.0, 5.0, 10.0, 20.0):
        found = _get(study, Case("14", "corner", "kalman_acc", radius_mm=r))
        if found is not None:
            rows.append((f"corner r = {r:g} mm at 21 m/min, Kalman acc, max", "\"good accuracy\" (Fig. 14)",
                         error_text(found.max_m)))
    fast = _get(study, Case("15", "corner", "kalman_acc", feed_m_min=50.0, radius_mm=18.0))
    if fast is not None:
        rows.append(("corner r = 18 mm at 50 m/min, Kalman acc, max", "\"possible\" (Fig. 15)", error_text(fast.max_m)))
    slow = _get(study, Case("13", "corner", "frequency_split", radius_mm=18.0, cutoff_frequency_hz=1.0))
    if slow is not None:
        rows.append(("corner r = 18 mm, frequency separation 1 Hz",
                     "large error: the scanner field limits it (Fig. 13)",
                     f"{error_text(slow.max_m)}, scanner saturated {slow.saturation_s * 1e3:.0f} ms"))
    return rows


def _case_table(results: list[CaseResult]) -> list[str]:
    lines = ["| case | TCP max | TCP RMS | machine max | scanner use x/y | saturated | run wall |",
             "|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| `{r.case.key}` | {error_text(r.max_m)} | {error_text(r.rms_m)} | {error_text(r.max_true_m)} | "
                     f"{r.scanner_use_pct:.0f} % | {r.saturation_s * 1e3:.0f} ms | {r.wall_s:.2f} s |")
    return lines


def write_report(study: StudyResult, config: MachineConfig, out_dir: Path, *, jobs: int) -> Path:
    """Markdown with the side-by-side table, Table 1, one section per figure and the wall time."""
    friction = config.plant.friction.x
    setup = (f"Generated {time.strftime('%Y-%m-%d %H:%M:%S')} by `hybridpos study paper` on the batch engine "
             f"(plant config hash `{config.config_hash()}`, scanner `{config.scanner.mode}`, field "
             f"±{config.scanner.field_half_width_m[0] * MM:g} mm, sensor noise "
             f"{'on, seed ' + str(config.sensors.seed) if config.sensors.noise_enabled else 'off'}). Max contour "
             "error = XY distance of every fine TCP sample to the exact programmed geometry over the cutting time "
             "(DESIGN §9); machine = tcp_true, the structure without scanner deflection.")
    wall = (f"**Wall time: {study.wall_s:.1f} s** for the whole study — model cache/identification "
            f"{study.identification_s:.1f} s, {len(study.results) + len(study.friction)} runs on {jobs} processes "
            f"{study.runs_s:.1f} s, figures and report {study.figures_s:.1f} s.")
    lines = ["# hybridpos study paper: Table 1 and Figs. 12–17", "", setup, "", wall, "",
             "## The paper's numbers beside ours", "", "| quantity | paper | ours |", "|---|---|---|"]
    lines += [f"| {q} | {p} | {o} |" for q, p, o in side_by_side(study)]
    if study.friction:
        method = ("0 m/min: the breakaway force, the largest friction before the X axis slides in a 200 N/s force "
                  "ramp with the drives off; the other rows: the mean X drive force at constant speed "
                  "(sim_node.friction_measure).")
        lines += ["", "## Table 1 — friction measured on the plant", "", method, "",
                  "| velocity | paper | measured | Eq. (4) | measured − paper |", "|---|---|---|---|---|"]
        paper = dict(TABLE_1)
        for p in study.friction:
            eq4 = float(stribeck_force_n(max(p.speed_m_min * M_MIN, 1e-9), friction))
            ref = paper.get(p.speed_m_min)
            diff = f"{p.force_n - ref:+.1f} N ({(p.force_n - ref) / ref * 100:+.2f} %)" if ref else "—"
            lines.append(f"| {p.speed_m_min:g} m/min | {ref if ref is not None else '—'} N | {p.force_n:.1f} N | "
                         f"{eq4:.1f} N | {diff} |")
        lines += ["", "![Table 1](table1_friction.png)"]
    for figure, title in FIGURES.items():
        results = [r for r in study.results.values() if r.case.figure == figure]
        if figure == "17":
            results = [r for r in study.results.values() if r.case.program == "mousehole"
                       and r.case.strategy.startswith("kalman")]
        if not results:
            continue
        lines += ["", f"## {title}", ""] + _case_table(results)
        if (out_dir / IMAGES[figure]).exists():
            lines += ["", f"![{title}]({IMAGES[figure]})"]
    shared = ("- Machine line of the Kalman cases: the run's own tcp_true. The axes get the path under `none` and "
              "every `kalman_*` strategy, so that is the uncompensated machine; no separate `none` run is made.")
    rerun = ("- Each case can be re-run through the ROS graph from this directory (the study writes its "
             "programs to `programs/`), e.g.:")
    lines += ["", "## Notes", "", shared, rerun, ""]
    one_per_strategy = {r.case.strategy: r.case for r in reversed(list(study.results.values()))}
    lines += [f"      {case.run_command()}" for case in reversed(one_per_strategy.values())]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
