"""`hybridpos program mousehole|corner ...`: write the paper's test programs (DESIGN §5) as G-code."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hybridpos.config import DEFAULT_CONFIG, load_config
from hybridpos.errors import BadInputError
from hybridpos.programs import LEG_MM, corner_gcode, mousehole_gcode
from trajectory_node.gcode import check_program


def _at_mm(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in mm (e.g. 100,-250), got {text!r}") from None
    return x, y


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("program", help="write the mousehole or a right-angle corner as G-code",
                       description="Write one of the paper's test programs (Fig. 11) as G-code, to stdout or -o FILE.")
    kinds = p.add_subparsers(dest="kind", metavar="KIND", required=True)
    for name, text in (("mousehole", "edge along +x, R18 notch toward -y with r9 fillets (paper Fig. 11)"),
                       ("corner", "along +x, tangent arc of radius R, then along +y")):
        k = kinds.add_parser(name, help=text, description=text)
        if name == "corner":
            k.add_argument("--radius-mm", type=_positive, required=True, help="edge radius R in mm")
            k.add_argument("--leg-mm", type=_positive, default=LEG_MM, help=f"leg length in mm (default {LEG_MM:g})")
        k.add_argument("--feed-m-min", type=_positive, default=21.0, help="cutting feed in m/min (default 21)")
        k.add_argument("--at-mm", type=_at_mm, default=(0.0, 0.0), metavar="X,Y",
                       help="placement in mm: the notch centre / the corner point (default 0,0)")
        k.add_argument("-o", "--output", type=Path, help="output file (default: stdout)")
        k.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="machine configuration (travel check)")
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    if args.kind == "mousehole":
        text = mousehole_gcode(args.feed_m_min, args.at_mm)
    else:
        try:
            text = corner_gcode(args.radius_mm, args.feed_m_min, args.at_mm, args.leg_mm)
        except ValueError as exc:
            raise BadInputError(str(exc)) from None
    config = load_config(args.config)
    _, errors = check_program(text, f"<{args.kind}>", travel=config.travel)
    if errors:
        raise BadInputError(f"the {args.kind} does not fit the machine: {errors[0]} (choose another --at-mm)")
    if args.output is None:
        sys.stdout.write(text)
    else:
        try:
            args.output.write_text(text)
        except OSError as exc:
            raise BadInputError(f"{args.output}: cannot write ({exc.strerror})") from None
    return 0
