"""`hybridpos bench score`: wall time of scoring a run per simulated second, on a 1500-segment program.

The program is a serpentine cut at 21 m/min: 8 mm lines joined by tangent r = 1.5 mm half circles turning
left and right in turn, one chain from M3 to M5 (about 27 s). It runs once on the batch engine (strategy
`none`); `score_recording` then rebuilds the geometry from the attached program and scores every fine sample
(best of 3 by wall time). Required: 0.2 s of scoring per simulated second (a bound row); stretch 0.1 s.
"""

from __future__ import annotations

import time

from compensator_node.strategy import StrategySettings
from hybridpos import engine
from hybridpos.bench.bounds import judge
from hybridpos.config import load_config
from hybridpos.scoring import score_recording
from trajectory_node.gcode import parse_program

LINE_MM, RADIUS_MM = 8.0, 1.5


def serpentine_program(n_segments: int = 1500, feed_m_min: float = 21.0) -> str:
    """A cut of n_segments (lines and tangent half circles), starting and ending at rest, along +x from x = −1.1 m."""
    x, y = -1100.0, 0.0
    lines = ["( hybridpos bench score: serpentine )", "G21 G90 G17 G61", f"G0 X{x:.3f} Y{y:.3f}", "M3",
             f"F{feed_m_min * 1000:g}"]
    up = True
    for k in range(n_segments):
        if k % 2 == 0:
            y += LINE_MM if up else -LINE_MM
            lines.append(f"G1 X{x:.3f} Y{y:.3f}")
        else:  # half circle to the right (+x): clockwise at the top, counter-clockwise at the bottom
            lines.append(f"{'G2' if up else 'G3'} X{x + 2 * RADIUS_MM:.3f} Y{y:.3f} I{RADIUS_MM:g} J0")
            x += 2 * RADIUS_MM
            up = not up
    return "\n".join(lines + ["M5", "M2"]) + "\n"


def bench_score(n_segments: int = 1500, repeats: int = 3) -> dict:
    """Run the serpentine once and time its scoring (best of `repeats`)."""
    config = load_config()
    program = parse_program(serpentine_program(n_segments), "serpentine.ngc", travel=config.travel)
    result = engine.run(program, StrategySettings("none"), config)
    best = None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        score = score_recording(result.recording)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        best = (wall, cpu) if best is None or wall < best[0] else best
    assert best is not None
    return {
        "segments": len(program.moves) - 1,
        "simulated_s": result.simulated_time_s,
        "fine_samples": len(result.recording.tcp_actual.times_ns),
        "score_s": best[0],
        "score_cpu_s": best[1],
        "score_s_per_simulated_s": best[0] / result.simulated_time_s,
        "bound": judge(f"score wall per simulated second, {n_segments}-segment serpentine",
                       best[0] / result.simulated_time_s, upper=0.2, unit="s", digits=3),
        "stretch_s_per_simulated_s": 0.1,
        "contour_max_m": score.contour.max_m,
    }


if __name__ == "__main__":
    import json

    print(json.dumps(bench_score(), indent=2))
