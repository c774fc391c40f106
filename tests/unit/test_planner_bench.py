"""The G-code benchmark's program and figures (small size here; `hybridpos bench gcode` runs 100 000 lines)."""

from __future__ import annotations

from hybridpos.bench.gcode_speed import bench_gcode, sheet_program
from hybridpos.config import load_config
from trajectory_node.gcode import parse_program
from trajectory_node.planner import plan_path


def test_sheet_program_has_the_requested_lines_and_plans_without_feed_reductions() -> None:
    text = sheet_program(5_000)
    assert len(text.splitlines()) == 5_000
    config = load_config()
    program = parse_program(text, "sheet.ngc", travel=config.travel)
    path = plan_path(program, config.path_limits)
    assert path.feed_reductions == ()
    assert 3_500 < len(program.moves) < 4_000  # 11-line rounded parts (9 moves), 7-line squares (5 moves)


def test_bench_reports_time_memory_and_sampling_cost() -> None:
    result = bench_gcode(n_lines=2_000)
    assert result["lines"] == 2_000 and result["parse_plan_s"] > 0.0
    assert set(result["peak_memory_mb"]) == {"200", "2000"}
    assert result["memory_ratio_10x_lines"] > 1.0
    assert result["sample_2_times_us"] > 0.0
    assert set(result["streamed"]["peak_memory_mb"]) == {"200", "2000"} and result["streamed"]["check_s"] > 0.0
    linuxcnc = result["linuxcnc"]  # the same streamed check through LinuxCNC's interpreter, when it is in the cache
    assert "skipped" in linuxcnc or (linuxcnc["check_s"] > 0.0 and linuxcnc["children_cpu_s"] > 0.0
                                     and set(linuxcnc["peak_memory_mb"]) == {"200", "2000"})
