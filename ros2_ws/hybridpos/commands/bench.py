"""`hybridpos bench graph|realtime|batch|identify|study|plant|gcode|score|compensator|sweep|accuracy|faults|bagread`:
figures as a table and JSON.

Exit 1 when any bound row of the result (hybridpos.bench.bounds: a dict with `met_required` False, anywhere in
it) misses its required bound; each such row is printed. Any benchmark gets this by returning bound rows.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from typing import Any

from hybridpos.bench.bounds import bound_failures

# benchmark name -> (module, function); each function returns a flat-ish dict of measured figures
BENCHMARKS = {
    "graph": ("hybridpos.bench.graph_speed", "bench_graph_and_batch"),
    "realtime": ("hybridpos.bench.realtime_speed", "bench_realtime"),
    "batch": ("hybridpos.bench.batch_speed", "bench_batch"),
    "identify": ("hybridpos.bench.coldstart_speed", "bench_identify"),
    "study": ("hybridpos.bench.coldstart_speed", "bench_study"),
    "plant": ("hybridpos.bench.plant_speed", "bench_plant"),
    "gcode": ("hybridpos.bench.gcode_speed", "bench_gcode"),
    "score": ("hybridpos.bench.score_speed", "bench_score"),
    "compensator": ("hybridpos.bench.compensator_speed", "bench_compensator"),
    "sweep": ("hybridpos.bench.sweep_speed", "bench_sweep"),
    "accuracy": ("hybridpos.bench.accuracy", "bench_accuracy"),
    "faults": ("hybridpos.bench.accuracy_faults", "bench_faults"),
    "bagread": ("hybridpos.bench.bagread_speed", "bench_bagread"),
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="speed benchmarks (table + JSON in reports/bench/)",
                       description="Measure speed: graph (lockstep cycles/s of the node processes against a bare "
                                   "4-process rclpy ring), realtime (--mode realtime: lateness, deadline misses, "
                                   "lag), batch (the batch engine against the plant alone), identify and study (cold "
                                   "start into an empty temporary model cache), plant "
                                   "(real-time factor), gcode (parse + plan), score (scoring per simulated second), "
                                   "compensator (filter step), accuracy (every accuracy table), faults (the fault "
                                   "tables of accuracy alone), bagread (a "
                                   "bag's bulk decode: cdrread against rosbags and mcap-ros2-support).")
    p.add_argument("name", choices=sorted(BENCHMARKS))
    p.add_argument("--json", action="store_true", help="print JSON only")
    p.add_argument("--out-dir", type=Path, default=Path("reports") / "bench")
    p.set_defaults(func=handle)


VERDICT = {True: "pass", False: "FAIL", None: "reported"}


def _rows(value: Any, prefix: str = "") -> list[tuple[str, str]]:
    """Flatten nested dicts and lists into (dotted key, value) rows; a bound row is one line with its verdict."""
    if isinstance(value, dict) and "met_required" in value:
        return [(prefix[:-1], f"{value['label']}: {value['measured']}, required {value['required']}: "
                              f"{VERDICT[value['met_required']]}")]
    if isinstance(value, dict):
        return [row for k, v in value.items() for row in _rows(v, f"{prefix}{k}.")]
    if isinstance(value, list) and any(isinstance(v, dict) for v in value):
        return [row for i, v in enumerate(value) for row in _rows(v, f"{prefix}{i}.")]
    return [(prefix[:-1], str(value))]


def handle(args: argparse.Namespace) -> int:
    module_name, function = BENCHMARKS[args.name]
    module = importlib.import_module(module_name)
    result = getattr(module, function)()
    args.out_dir.mkdir(parents=True, exist_ok=True)
    out = args.out_dir / f"{args.name}.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"bench {args.name}")
        if hasattr(module, "render"):  # a benchmark with tables renders itself
            print(module.render(result))
        else:
            rows = _rows(result)
            width = max(len(k) for k, _ in rows)
            for key, value in rows:
                print(f"  {key:<{width}}  {value}")
        print(f"(JSON: {out})")
    failures = bound_failures(result)
    if failures:
        print(f"bench {args.name}: {len(failures)} row(s) miss their required bound:", file=sys.stderr)
        for line in failures:
            print(f"  FAIL {line}", file=sys.stderr)
        return 1
    return 0
