"""`hybridpos score BAG [--json]`: contour, focus, path-speed and scanner score of a recorded run (DESIGN §9).

Writes `<bag stem>.score.md` and `<bag stem>.score.json` next to the bag and prints a table (or the JSON).
Exit 1 for an incomplete run (its program did not reach its end, or its recorder was cut): the score is still
written, and says so in its first line.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hybridpos.bagio import load_recording
from hybridpos.errors import BagError
from hybridpos.report import print_score
from hybridpos.scoring import score_recording


def handle(args: argparse.Namespace) -> int:
    bag = Path(args.bag)
    recording = load_recording(bag)
    try:
        score = score_recording(recording)
    except BagError as exc:
        raise BagError(f"{bag}: {exc}") from None
    print_score(score, as_json=args.json, bag_path=bag)
    return 0 if score.run_complete else 1


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "score", help="score a recorded run: contour error, focus, path speed, scanner use",
        description="Score a recorded run against the program attached to the bag: XY contour error of every fine "
                    "TCP sample (and of tcp_true) over cutting time, focus error, path-speed constancy, scanner use "
                    "and saturation, path lag, outcome and faults. Writes <bag stem>.score.md and .score.json next to "
                    "the bag; exit 1 when the run is incomplete (the score is still written).",
    )
    p.add_argument("bag", metavar="BAG", help="an MCAP bag written by `hybridpos run`")
    p.add_argument("--json", action="store_true", help="print the score as JSON (SI units) instead of the table")
    p.set_defaults(func=handle)
