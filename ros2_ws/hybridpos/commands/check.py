"""`hybridpos check PROGRAM`: parse and plan a G-code program; print every error, or a summary."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hybridpos.cli_options import add_interpreter_option
from hybridpos.config import DEFAULT_CONFIG, load_config
from trajectory_node.gcode import check_file
from trajectory_node.planner import plan_path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check", help="check a G-code program (errors, or moves, length, duration, feed reductions)",
                       description="Parse PROGRAM and plan it with the machine's path limits. Prints every error "
                                   "as PROGRAM:LINE:COL: message (exit 2), or a summary (exit 0).")
    p.add_argument("program", type=Path, help="G-code file")
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="machine configuration (travel, limits)")
    p.add_argument("--notes", action="store_true", help="also print the notes (ignored codes, dropped moves)")
    add_interpreter_option(p)
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    program, errors = check_file(args.program, travel=config.travel, kerf_widths_m=config.kerf.kerf_width_m,
                                 interpreter=args.interpreter)
    if errors:
        for err in errors:
            print(err, file=sys.stderr)
        print(f"{args.program}: {len(errors)} error(s)", file=sys.stderr)
        return 2
    assert program is not None
    path = plan_path(program, config.path_limits)
    cutting = sum(1 for m in program.moves if m.laser_on)
    print(f"{args.program}: ok ({args.interpreter} interpreter)")
    print(f"  moves             {len(program.moves)} ({cutting} cutting, "
          f"{sum(1 for m in program.moves if m.rapid)} rapid)")
    print(f"  cutting length    {program.cutting_length_m * 1e3:.3f} mm")
    print(f"  duration          {path.duration_s:.4f} s")
    print(f"  feed reductions   {len(path.feed_reductions)}")
    for red in path.feed_reductions:
        print(f"    {red.describe()}")
    print(f"  notes             {len(program.notes)}{'' if args.notes or not program.notes else ' (--notes)'}")
    if args.notes:
        for note in program.notes:
            print(f"    {note}")
    return 0
