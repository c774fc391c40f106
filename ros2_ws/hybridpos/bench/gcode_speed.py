"""`hybridpos bench gcode`: parse + plan a generated 100 000-line program; time, memory, sampling cost.

The program is a sheet of nested parts as CAM output has them: per part a G0 to its start, M3, a contour
and M5. Even parts are rounded rectangles (20 × 10 mm, r = 2 mm corners: lines and tangent arcs, one
chain at constant F), odd parts are sharp squares (every corner stops at rest). Memory is the peak of
tracemalloc during parse + plan, measured at 10 000 and 100 000 lines (a separate, untimed pass). `streamed`:
the same from the file as `check` reads it (ProgramReader into plan_sections), whose memory does not grow with
the program.
With LinuxCNC's interpreter in the cache (trajectory_node.linuxcnc_tree), the same streamed check is also run through
it (`check --interpreter linuxcnc`: its two processes interpret while the moves are built and planned); CPU times
are given for this process and for its child processes (wall times depend on the machine's load, given too).
Required (bound rows, hybridpos.bench.bounds), pro rata for other sizes: parse + plan of 100 000 lines <= 2 s;
the same through LinuxCNC's interpreter <= 3 s.
"""

from __future__ import annotations

import os
import resource
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np

from hybridpos.bench.bounds import judge
from hybridpos.config import PathLimits, load_config
from trajectory_node.gcode import parse_program, program_reader
from trajectory_node.planner import PlannedPath, plan_path, plan_sections

PITCH_X_MM, PITCH_Y_MM = 25.0, 15.0


def _part(x: float, y: float, rounded: bool) -> list[str]:
    if rounded:  # 20 x 10 mm, r = 2 mm corners, counter-clockwise from the bottom edge
        return [f"G0 X{x + 2:.3f} Y{y:.3f}", "M3",
                f"G1 X{x + 18:.3f} Y{y:.3f}", f"G3 X{x + 20:.3f} Y{y + 2:.3f} I0 J2",
                f"G1 X{x + 20:.3f} Y{y + 8:.3f}", f"G3 X{x + 18:.3f} Y{y + 10:.3f} I-2 J0",
                f"G1 X{x + 2:.3f} Y{y + 10:.3f}", f"G3 X{x:.3f} Y{y + 8:.3f} I0 J-2",
                f"G1 X{x:.3f} Y{y + 2:.3f}", f"G3 X{x + 2:.3f} Y{y:.3f} I2 J0", "M5"]
    return [f"G0 X{x:.3f} Y{y:.3f}", "M3", f"G1 X{x + 10:.3f} Y{y:.3f}", f"G1 X{x + 10:.3f} Y{y + 10:.3f}",
            f"G1 X{x:.3f} Y{y + 10:.3f}", f"G1 X{x:.3f} Y{y:.3f}", "M5"]


def sheet_program(n_lines: int, travel_x_m: tuple[float, float] = (-1.5, 1.5)) -> str:
    """About n_lines of G-code (parts on a grid, row by row; wraps to a second layer of rows when full)."""
    lines = ["( hybridpos bench gcode: generated sheet )", "G21 G90 G17 G61 F21000"]
    cols = int((travel_x_m[1] - travel_x_m[0]) * 1e3 // PITCH_X_MM) - 1
    rows = int(1900 // PITCH_Y_MM)
    k = 0
    while len(lines) < n_lines - 1:
        col, row = k % cols, (k // cols) % rows
        lines += _part(travel_x_m[0] * 1e3 + 5 + col * PITCH_X_MM, -950 + row * PITCH_Y_MM, k % 2 == 0)
        k += 1
    lines.append("M2")
    return "\n".join(lines[:n_lines - 1] + ["M2"]) + "\n"


def _parse_and_plan(text: str, limits: PathLimits) -> tuple[float, float, float, PlannedPath]:
    """Wall time of parse and of plan, CPU time of both (less sensitive to other load), the path."""
    config = load_config()
    c0, t0 = time.process_time(), time.perf_counter()
    program = parse_program(text, "sheet.ngc", travel=config.travel)
    t1 = time.perf_counter()
    path = plan_path(program, limits)
    t2, c2 = time.perf_counter(), time.process_time()
    return t1 - t0, t2 - t1, c2 - c0, path


def _peak_memory_mb(run: Callable[[], object]) -> float:
    """Peak traced Python memory of `run()`, MB."""
    tracemalloc.start()
    try:
        run()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def _cpu_s(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def _streamed_check(path: Path, limits: PathLimits, interpreter: str) -> tuple[float, float, float]:
    """Wall time, CPU time of this process and of its child processes (LinuxCNC's two, waited for when the read
    ends) of reading the file and planning it as a stream (what `check` does)."""
    config = load_config()
    c0, k0, t0 = _cpu_s(resource.RUSAGE_SELF), _cpu_s(resource.RUSAGE_CHILDREN), time.perf_counter()
    reader = program_reader(path, travel=config.travel, interpreter=interpreter)
    for _ in plan_sections(reader, limits):
        pass
    assert not reader.errors, reader.errors[:1]
    t1 = time.perf_counter()
    return t1 - t0, _cpu_s(resource.RUSAGE_SELF) - c0, _cpu_s(resource.RUSAGE_CHILDREN) - k0


def _streamed(text: str, small: str, limits: PathLimits, interpreter: str = "builtin", runs: int = 3) -> dict:
    """The streamed check of the program (best of `runs` by wall time) and its peak memory at n/10 and n lines."""
    with tempfile.TemporaryDirectory() as tmp:
        big_file, small_file = Path(tmp) / "sheet.ngc", Path(tmp) / "sheet_small.ngc"
        big_file.write_text(text)
        small_file.write_text(small)
        wall_s, cpu_s, children_cpu_s = min(_streamed_check(big_file, limits, interpreter) for _ in range(runs))
        mem_small, mem_large = (_peak_memory_mb(lambda f=f: _streamed_check(f, limits, interpreter))
                                for f in (small_file, big_file))
    lines = len(text.splitlines())
    out = {"check_s": wall_s, "check_cpu_s": cpu_s}
    if interpreter != "builtin":
        out["children_cpu_s"] = children_cpu_s
    return {**out, "peak_memory_mb": {str(lines // 10): mem_small, str(lines): mem_large},
            "memory_ratio_10x_lines": mem_large / mem_small}


def _linuxcnc(text: str, small: str, limits: PathLimits) -> dict:
    """`check --interpreter linuxcnc` of the program, streamed (best of 2), its peak memory (this process; the
    two LinuxCNC processes stream too), or why not."""
    from trajectory_node.linuxcnc_tree import find_tree

    if find_tree() is None:
        return {"skipped": "LinuxCNC not in the cache (python -m trajectory_node.linuxcnc_tree fetches it)"}
    out = _streamed(text, small, limits, "linuxcnc", runs=2)
    lines = len(text.splitlines())
    return {**out, "required": judge(f"check --interpreter linuxcnc (streamed: read + plan) of {lines} lines",
                                     out["check_s"], upper=3.0 * lines / 100_000, unit="s", digits=3)}


def bench_gcode(n_lines: int = 100_000) -> dict:
    """Time parse + plan of an n_lines program (best of 3 by wall time), peak memory at n/10 and n lines,
    and the cost of sample(): one call with 2 times (the node's 1 ms call) and one 1 kHz batch."""
    limits = load_config().path_limits
    text = sheet_program(n_lines)
    small = sheet_program(n_lines // 10)
    runs = [_parse_and_plan(text, limits) for _ in range(3)]
    parse_s, plan_s, cpu_s, path = min(runs, key=lambda r: r[0] + r[1])
    t_pair = np.array([0.5 * path.duration_s, 0.5 * path.duration_s + 1e-3])
    n_calls = 20_000
    t0 = time.perf_counter()
    for _ in range(n_calls):
        path.sample(t_pair)
    pair_us = (time.perf_counter() - t0) / n_calls * 1e6
    t_run = np.arange(0.0, min(path.duration_s, 600.0), 1e-3)
    t0 = time.perf_counter()
    path.sample(t_run)
    batch_s = time.perf_counter() - t0
    mem_small, mem_large = (_peak_memory_mb(lambda t=t: _parse_and_plan(t, limits)) for t in (small, text))
    return {
        "load_average_1min": os.getloadavg()[0],  # at the end: the machine's load while it ran (2 cores here)
        "lines": n_lines,
        "moves": len(path.program.moves),
        "planned_segments": len(path.segments),
        "program_duration_s": path.duration_s,
        "parse_s": parse_s,
        "plan_s": plan_s,
        "parse_plan_s": parse_s + plan_s,
        "parse_plan_cpu_s": cpu_s,
        "required": [judge(f"parse + plan of {n_lines} lines", parse_s + plan_s, upper=2.0 * n_lines / 100_000,
                           unit="s", digits=3)],
        "peak_memory_mb": {str(n_lines // 10): mem_small, str(n_lines): mem_large},
        "memory_ratio_10x_lines": mem_large / mem_small,
        "sample_2_times_us": pair_us,
        "sample_batch_1khz_samples": len(t_run),
        "sample_batch_s": batch_s,
        "streamed": _streamed(text, small, limits),
        "linuxcnc": _linuxcnc(text, small, limits),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(bench_gcode(), indent=2))
