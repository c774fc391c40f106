"""`hybridpos check PROGRAM`: parse and plan a G-code program; print every error, or a summary.

The program is read and planned as a stream (a 2 M-move program in bounded memory); the counts are taken as the
moves go by."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path

from hybridpos.cli_options import add_interpreter_option
from hybridpos.config import DEFAULT_CONFIG, load_config
from trajectory_node.gcode import Dwell, Move, program_reader
from trajectory_node.planner import plan_sections


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check", help="check a G-code program (errors, or moves, length, duration, feed reductions)",
                       description="Parse PROGRAM and plan it with the machine's path limits. Prints every error "
                                   "as PROGRAM:LINE:COL: message (exit 2), or a summary (exit 0).")
    p.add_argument("program", type=Path, help="G-code file")
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="machine configuration (travel, limits)")
    p.add_argument("--notes", action="store_true", help="also print the notes (ignored codes, dropped moves)")
    add_interpreter_option(p)
    p.set_defaults(func=handle)


class _Tally:
    """Counts of the moves going past (a program without M3/M4/M5 cuts on every feed move: both are kept)."""

    def __init__(self) -> None:
        self.moves = self.rapid = self.laser = self.feed = 0
        self.laser_length_m = self.feed_length_m = 0.0

    def count(self, items: Iterable[Move | Dwell]) -> Iterator[Move | Dwell]:
        for item in items:
            if isinstance(item, Move):
                self.moves += 1
                self.rapid += item.rapid
                if item.laser_on or not item.rapid:
                    length = item.segment.length
                    if item.laser_on:
                        self.laser += 1
                        self.laser_length_m += length
                    if not item.rapid:
                        self.feed += 1
                        self.feed_length_m += length
            yield item


def handle(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    reader = program_reader(args.program, travel=config.travel, kerf_widths_m=config.kerf.kerf_width_m,
                            interpreter=args.interpreter)
    tally = _Tally()
    duration_s, reductions = 0.0, []
    for section in plan_sections(tally.count(reader), config.path_limits):  # streamed: bounded memory
        reductions += section.feed_reductions
        duration_s = section.duration_s
    if reader.errors:
        for err in reader.errors:
            print(err, file=sys.stderr)
        print(f"{args.program}: {len(reader.errors)} error(s)", file=sys.stderr)
        return 2
    every_feed = reader.cuts_every_feed_move
    cutting = tally.feed if every_feed else tally.laser
    cutting_length_m = tally.feed_length_m if every_feed else tally.laser_length_m
    print(f"{args.program}: ok ({args.interpreter} interpreter)")
    print(f"  moves             {tally.moves} ({cutting} cutting, {tally.rapid} rapid)")
    print(f"  cutting length    {cutting_length_m * 1e3:.3f} mm")
    print(f"  duration          {duration_s:.4f} s")
    print(f"  feed reductions   {len(reductions)}")
    for red in reductions:
        print(f"    {red.describe()}")
    notes = reader.notes
    print(f"  notes             {len(notes)}{'' if args.notes or not notes else ' (--notes)'}")
    if args.notes:
        for note in notes:
            print(f"    {note}")
    return 0
