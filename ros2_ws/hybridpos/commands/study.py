"""`hybridpos study paper|robustness`: the paper's Table 1 and Figs. 12–17, or the robustness sweep of issue 12."""

from __future__ import annotations

import argparse
from pathlib import Path

from hybridpos.cli_options import add_config_options, config_from_args
from hybridpos.errors import BadInputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help="paper: the paper's Table 1 and Figs. 12-17 (reports/paper/); robustness: "
                                     "max contour error when the machine differs from its model "
                                     "(reports/robustness/)",
                       description="paper: run every case of the paper's Table 1 and Figs. 12-17 on the batch engine "
                                   "in parallel processes, draw the figures in the paper's style and write "
                                   "reports/paper/report.md with the paper's numbers beside ours. robustness: vary "
                                   "the simulated machine (first bridge mode, head mass, bridge damping, friction, a "
                                   "mode ramp during the cut) under models identified on the nominal machine, for "
                                   "every strategy on the mousehole and a corner; one PNG per parameter and "
                                   "reports/robustness/report.md. Kalman models come from the cache (identified "
                                   "first when missing); the robustness study never identifies a varied machine.")
    p.add_argument("name", choices=("paper", "robustness"), help="the study to run")
    p.add_argument("--out-dir", type=Path, help="default: reports/<name>")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default: 2)")
    add_config_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    if args.jobs < 1:
        raise BadInputError(f"--jobs {args.jobs}: needs at least 1 worker process")
    config = config_from_args(args)
    out_dir = args.out_dir or Path("reports") / args.name
    if args.name == "robustness":
        from hybridpos.study.robustness import study_robustness

        robust = study_robustness(out_dir, config, jobs=args.jobs, show_progress=not args.no_progress)
        for path in robust.files or []:
            print(path)
        print(f"study robustness: {len(robust.results)} runs in {robust.wall_s:.1f} s wall ({args.jobs} workers; "
              f"model cache {robust.models_s:.1f} s, runs {robust.runs_s:.1f} s)")
        return 0
    from hybridpos.study.paper import study_paper

    study = study_paper(out_dir, config, jobs=args.jobs, show_progress=not args.no_progress)
    for path in study.files:
        print(path)
    print(f"study paper: {len(study.results)} cases + {len(study.friction)} friction measurements in "
          f"{study.wall_s:.1f} s wall (identification/model cache {study.identification_s:.1f} s, runs "
          f"{study.runs_s:.1f} s, figures {study.figures_s:.1f} s)")
    return 0
