"""Rendering a `Score` (hybridpos.scoring): Markdown and JSON next to the bag, a compact terminal table.

This is the units edge: errors in µm, lengths in mm, feeds in m/min, times in ms or s. The JSON stays in SI
with the unit in every key (it is `Score.to_dict()`), so that tools read it without conversions.
"""

from __future__ import annotations

import json
from pathlib import Path

from hybridpos.scoring import (
    AT_FEED_TOLERANCE,
    ON_PATH_TOLERANCE_M,
    SPEED_WINDOW_S,
    WINDOW_TOLERANCE_M,
    ErrorStats,
    Score,
)

UM_PER_M = 1e6
MM_PER_M = 1e3
M_MIN_PER_M_S = 60.0
AXES = ("x", "y", "z")


def _f(value: float | None, scale: float = 1.0, digits: int = 2, signed: bool = False) -> str:
    if value is None:
        return "–"
    return f"{value * scale:+.{digits}f}" if signed else f"{value * scale:.{digits}f}"


def _error_row(name: str, e: ErrorStats) -> str:
    return (f"| {name} | {_f(e.max_m, UM_PER_M)} | {_f(e.rms_m, UM_PER_M)} | {_f(e.p95_m, UM_PER_M)} | "
            f"{_f(e.at_s, 1.0, 4)} |")


def verdict(score: Score) -> str:
    """One line: incomplete (and why) first, else the outcome."""
    if not score.run_complete:
        return (f"**INCOMPLETE RUN, outcome {score.outcome}**: {score.incomplete_reason}; the score covers only what "
                "was recorded." + (f" {score.outcome_message}" if score.outcome_message else ""))
    return f"Outcome: **{score.outcome}**" + (f" ({score.outcome_message})" if score.outcome_message else "") + "."


def _fault_lines(score: Score) -> list[str]:
    out = ["## Faults", ""]
    if score.faults_injected:
        out += ["| injected | value | start s | detected | latency ms |", "|---|---:|---:|---|---:|"]
        out += [f"| {f.signal} {f.axis} {f.kind} | {_f(f.value, 1.0, 4)} | {f.start_s:.4f} | "
                f"{'yes' if f.detected else 'no'} | {_f(f.latency_s, 1e3, 1)} |" for f in score.faults_injected]
        out.append("")
    if score.faults:
        out += ["| detected at s | node | signal | axis | kind | level | message |", "|---:|---|---|---|---|---|---|"]
        out += [f"| {f.stamp_s:.4f} | {f.node} | {f.signal} | {f.axis} | {f.kind} | "
                f"{'ERROR' if f.level >= 2 else 'WARN'} | {f.message} |" for f in score.faults]
    else:
        out.append("No fault detected.")
    return [*out, ""]


def render_markdown(score: Score) -> str:
    """The full report: verdict first, summary tables, faults, the per-segment table and the definitions used."""
    sp, sc, lag = score.speed, score.scanner, score.path_lag
    out = [verdict(score), "", f"# Score: {score.program_name or 'unnamed program'}", ""]
    out += [
        (f"Cutting window {score.window_start_s:.4f} s – {score.window_end_s:.4f} s; cutting time "
        f"{score.cutting_time_s * 1e3:.1f} ms ({score.contour.n_samples} fine samples of "
        f"{score.n_window_samples} in the window)."),
        "",
        "## Contour error (XY distance to the programmed geometry, every fine sample)",
        "",
        "| TCP | max µm | RMS µm | p95 µm | max at s |",
        "|---|---:|---:|---:|---:|",
        _error_row("actual (/tcp/actual)", score.contour),
        _error_row("structure, uncompensated (/machine/tcp_true)", score.contour_true),
        "",
        "## Focus error (z − programmed z)",
        "",
        "| | max µm | RMS µm | p95 µm | max at s |",
        "|---|---:|---:|---:|---:|",
        _error_row("absolute focus error", score.focus),
        "",
        f"Signed mean: {_f(score.focus_signed_mean_m, UM_PER_M, signed=True)} µm.",
        "",
        "## Path speed of the TCP",
        "",
        "| mean m/min | mean deviation % | RMS deviation % | max deviation % | at feed, % of cutting samples |",
        "|---:|---:|---:|---:|---:|",
        (f"| {_f(sp.mean_m_s, M_MIN_PER_M_S, 3)} | {_f(sp.mean_deviation_pct, 1.0, 3, True)} | "
        f"{_f(sp.rms_deviation_pct, 1.0, 3)} | {_f(sp.max_deviation_pct, 1.0, 3, True)} | "
        f"{_f(sp.at_feed_fraction, 100.0, 1)} |"),
        "",
        "## Path lag of the TCP behind the setpoint (along the programmed path)",
        "",
        "| max mm | RMS mm | max ms | RMS ms |",
        "|---:|---:|---:|---:|",
        (f"| {_f(lag.max_distance_m, MM_PER_M, 3)} | {_f(lag.rms_distance_m, MM_PER_M, 3)} | "
         f"{_f(lag.max_time_s, 1e3, 2)} | {_f(lag.rms_time_s, 1e3, 2)} |"),
        "",
        "## Scanner",
        "",
        "| axis | field ± mm | max abs mm | use % | saturation ms |",
        "|---|---:|---:|---:|---:|",
        *(f"| {a} | {_f(sc.field_half_width_m[i], MM_PER_M, 1)} | {_f(sc.max_abs_m[i], MM_PER_M, 3)} | "
          f"{_f(sc.use_pct[i], 1.0, 1)} | {_f(sc.saturation_time_per_axis_s[i], 1e3, 1)} |" for i, a in enumerate(AXES)),
        "",
        f"Saturation time (any axis): {sc.saturation_time_s * 1e3:.1f} ms.",
        "",
        *_fault_lines(score),
        "## Per cutting segment (samples assigned to their nearest segment)",
        "",
        "| # | line | kind | length mm | radius mm | feed m/min | samples | max µm | RMS µm | max true µm | RMS true µm |",
        "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in score.segments:
        out.append(
            f"| {s.index} | {s.line if s.line is not None else '–'} | {s.kind} | {_f(s.length_m, MM_PER_M, 3)} | "
            f"{_f(s.radius_m, MM_PER_M, 3)} | {_f(s.feed_m_s, M_MIN_PER_M_S, 3)} | {s.n_samples} | "
            f"{_f(s.max_m, UM_PER_M)} | {_f(s.rms_m, UM_PER_M)} | {_f(s.max_true_m, UM_PER_M)} | "
            f"{_f(s.rms_true_m, UM_PER_M)} |")
    out += [
        "",
        "## Definitions",
        "",
        (f"- Cutting window: from the first stamp at which the setpoint is within {WINDOW_TOLERANCE_M:g} m of the "
        f"start of the first cutting move to the last stamp at which it is within {WINDOW_TOLERANCE_M:g} m of the "
        "end of the last one."),
        (f"- Cutting samples: fine samples in the window whose setpoint (quintic Hermite of the two-point command "
        f"at the sample's time) lies within {ON_PATH_TOLERANCE_M * UM_PER_M:g} µm of the cutting geometry; "
        "rapids between cuts are dropped."),
        ("- Contour error: XY distance to the nearest cutting segment (exact lines and arcs of the attached "
        "program). Focus error: z minus the programmed z at the XY-nearest point."),
        (f"- Path speed: fine-sample polyline length over a centred {SPEED_WINDOW_S * 1e3:g} ms window, against "
        f"the programmed feed where the setpoint runs at it (within {AT_FEED_TOLERANCE * 100:g} %) over the "
        "whole window."),
        ("- Saturation: cutting cycles with a scanner command beyond the field or the scanner state at the "
        "field limit."),
        ("- Path lag: along-path position of the setpoint minus that of the TCP (their nearest points on the "
         "cutting geometry); time lag: how long ago the setpoint was where the TCP is."),
        ("- Outcome (DESIGN §10): failed when the run did not reach its last stamp, degraded when an input was "
         "left out after a detected fault, completed otherwise; a fault's latency is its first status − its start."),
        "",
    ]
    return "\n".join(out)


def render_json(score: Score) -> str:
    return json.dumps(score.to_dict(), indent=2, allow_nan=False) + "\n"


def render_table(score: Score) -> str:
    """A compact summary for the terminal."""
    sp, sc, lag = score.speed, score.scanner, score.path_lag
    head = (f"INCOMPLETE RUN ({score.incomplete_reason}), outcome {score.outcome}" if not score.run_complete
            else f"outcome {score.outcome}")
    rows = [
        head + (f": {score.outcome_message}" if score.outcome_message else ""),
        (f"score  {score.program_name or 'unnamed program'}  cutting {score.cutting_time_s:.3f} s "
        f"({score.contour.n_samples} fine samples){'  [bag was cut]' if score.bag_cut else ''}"),
        f"{'':22}{'max µm':>10}{'RMS µm':>10}{'p95 µm':>10}",
    ]
    for name, e in (("contour, actual", score.contour), ("contour, tcp_true", score.contour_true),
                    ("focus |z error|", score.focus)):
        rows.append(f"{name:22}{_f(e.max_m, UM_PER_M):>10}{_f(e.rms_m, UM_PER_M):>10}{_f(e.p95_m, UM_PER_M):>10}")
    rows.append(f"path speed  mean {_f(sp.mean_m_s, M_MIN_PER_M_S, 3)} m/min, deviation max "
                f"{_f(sp.max_deviation_pct, 1.0, 3, True)} % (RMS {_f(sp.rms_deviation_pct, 1.0, 3)} %), "
                f"at feed {_f(sp.at_feed_fraction, 100.0, 1)} % of cutting")
    rows.append(f"path lag    max {_f(lag.max_distance_m, MM_PER_M, 3)} mm (RMS {_f(lag.rms_distance_m, MM_PER_M, 3)}),"
                f" max {_f(lag.max_time_s, 1e3, 2)} ms (RMS {_f(lag.rms_time_s, 1e3, 2)})")
    if score.faults:
        rows.append("faults      " + "; ".join(f"{f.signal} {f.axis} {f.kind} at {f.stamp_s:.4f} s"
                                               for f in score.faults))
    use = ", ".join(f"{a} {_f(sc.max_abs_m[i], MM_PER_M, 2)} mm ({_f(sc.use_pct[i], 1.0, 0)} %)"
                    for i, a in enumerate(AXES))
    rows.append(f"scanner     {use}; saturated {sc.saturation_time_s * 1e3:.1f} ms")
    return "\n".join(rows)


def report_paths(bag: Path) -> tuple[Path, Path]:
    """`<bag stem>.score.md` and `<bag stem>.score.json` next to the bag."""
    return bag.with_name(f"{bag.stem}.score.md"), bag.with_name(f"{bag.stem}.score.json")


def write_reports(score: Score, bag: Path) -> tuple[Path, Path]:
    md, js = report_paths(bag)
    md.write_text(render_markdown(score))
    js.write_text(render_json(score))
    return md, js


def print_score(score: Score, *, as_json: bool = False, bag_path: Path | None = None) -> None:
    """Print the table (or the JSON alone); with `bag_path`, write the Markdown and JSON next to the bag first."""
    paths = write_reports(score, Path(bag_path)) if bag_path is not None else None
    if as_json:
        print(render_json(score), end="")
        return
    print(render_table(score))
    if paths is not None:
        print(f"wrote {paths[0]} and {paths[1]}")
