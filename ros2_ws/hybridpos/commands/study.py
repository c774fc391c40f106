"""`hybridpos study paper`: Table 1 and Figs. 12–17 of the paper regenerated, with a Markdown report."""

from __future__ import annotations

import argparse
from pathlib import Path

from hybridpos.cli_options import add_config_options, config_from_args
from hybridpos.errors import BadInputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help="regenerate the paper's Table 1 and Figs. 12-17 (reports/paper/)",
                       description="Run every case of the paper's Table 1 and Figs. 12-17 on the batch engine in "
                                   "parallel processes, draw the figures in the paper's style and write "
                                   "reports/paper/report.md with the paper's numbers beside ours. Kalman models "
                                   "come from the cache (identified first when missing).")
    p.add_argument("name", choices=("paper",), help="the study to run")
    p.add_argument("--out-dir", type=Path, default=Path("reports") / "paper", help="default: reports/paper")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default: 2)")
    add_config_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    from hybridpos.study.paper import study_paper

    if args.jobs < 1:
        raise BadInputError(f"--jobs {args.jobs}: needs at least 1 worker process")
    config = config_from_args(args)
    study = study_paper(args.out_dir, config, jobs=args.jobs, show_progress=not args.no_progress)
    for path in study.files:
        print(path)
    print(f"study paper: {len(study.results)} cases + {len(study.friction)} friction measurements in "
          f"{study.wall_s:.1f} s wall (identification/model cache {study.identification_s:.1f} s, runs "
          f"{study.runs_s:.1f} s, figures {study.figures_s:.1f} s)")
    return 0
