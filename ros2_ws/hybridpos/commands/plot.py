"""`hybridpos plot BAG`: PNGs of one recorded run (path vs TCP with zooms, contour error, scanner, path speed)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="PNGs of a recorded run into reports/plot/",
                       description="Plot a bag: programmed path, machine (tcp_true) and TCP in XY with zooms on the "
                                   "largest errors, contour error over time, scanner deflection with its field "
                                   "limits, path speed. Paper style: programmed dotted, machine dashed, TCP solid.")
    p.add_argument("bag", type=Path, help="MCAP recording of `hybridpos run`")
    p.add_argument("--out-dir", type=Path, default=Path("reports") / "plot", help="output directory "
                   "(default: reports/plot)")
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    from hybridpos.bagio import load_recording
    from hybridpos.plots import plot_recording

    for path in plot_recording(load_recording(args.bag), args.out_dir, args.bag.stem):  # BagError for no bag file
        print(path)
    return 0
