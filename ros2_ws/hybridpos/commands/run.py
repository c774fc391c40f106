"""`hybridpos run PROGRAM --strategy S`: one run through the ROS graph (default) or the batch engine."""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

from compensator_node.registry import STRATEGY_NAMES, validate
from compensator_node.strategy import StrategySettings
from hybridpos.cli_options import add_config_options, add_interpreter_option, add_live_view_options, config_from_args
from hybridpos.errors import BadInputError, BagError, RunFailed
from hybridpos.output_path import writable_file


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a G-code program through the graph and score it",
                       description="Run PROGRAM through the four-node ROS graph (or the in-process batch engine), "
                                   "record every topic to MCAP and print the score table.")
    p.add_argument("program", type=Path, help="G-code file (e.g. ros2_ws/programs/mousehole.ngc)")
    p.add_argument("--strategy", choices=STRATEGY_NAMES, default="none", help="compensation strategy (default: none)")
    p.add_argument("--filter-order", type=int, choices=(1, 2), default=StrategySettings.filter_order,
                   help="frequency_split low-pass order (default: 1)")
    p.add_argument("--cutoff-frequency-hz", type=float, default=StrategySettings.cutoff_frequency_hz,
                   help="frequency_split cut-off in Hz (default: 3.0)")
    p.add_argument("--scanner-precompensation", action="store_true",
                   help="pass the scanner command through the inverse of the dynamic scanner model "
                        "(needs scanner.mode: dynamic, e.g. in --scenario)")
    p.add_argument("--engine", choices=("ros", "batch"), default="ros", help="ros: node processes (default); "
                   "batch: the same cores in one process")
    bag = p.add_mutually_exclusive_group()
    bag.add_argument("--bag", type=Path, help="MCAP output (default: bags/<program>_<strategy>_<time>.mcap); "
                     "missing directories are created, an unwritable place is refused before the run")
    bag.add_argument("--no-bag", action="store_true", help="do not record")
    p.add_argument("--model-dir", type=Path, help="Kalman models (default: the cache of this plant "
                   "configuration; identified first when empty)")
    add_config_options(p)
    add_interpreter_option(p)
    p.add_argument("--mode", choices=("lockstep", "realtime"), help="override timing.mode (ROS engine)")
    add_live_view_options(p)
    p.add_argument("--namespace", default="", metavar="NAME",
                   help="run the machine under the ROS namespace NAME (its topics, /clock, /tf and /diagnostics "
                        "as /NAME/..., TF frames NAME/...), so several machines share one ROS domain (ROS engine)")
    p.add_argument("--domain-id", type=int, metavar="N",
                   help="run in ROS_DOMAIN_ID N, shared with what else runs there (default: a free private one; "
                        "give machines in one domain different --namespace; ROS engine)")
    p.add_argument("--params-file", type=Path, metavar="FILE",
                   help="ROS parameters YAML given to every node after hybridpos' own (ROS engine)")
    p.add_argument("--json", action="store_true", help="print the score as JSON")
    p.add_argument("--ros-args", nargs=argparse.REMAINDER, default=[], metavar="ARG",
                   help="everything after it goes to every node as ROS arguments, after hybridpos' own "
                        "(e.g. --ros-args -p compensator_node:cutoff_frequency_hz:=5.0; ROS engine; last option)")
    p.set_defaults(func=handle)


NAMESPACE_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def check_namespace(namespace: str) -> None:
    """A ROS namespace: tokens of letters, digits and underscores (not starting with a digit) separated by '/'."""
    tokens = namespace.strip("/").split("/") if namespace.strip("/") else []
    bad = [t for t in tokens if not NAMESPACE_TOKEN.fullmatch(t)]
    if bad or "//" in namespace:
        raise BadInputError(f"--namespace {namespace!r}: not a ROS namespace (tokens of letters, digits and '_', "
                            "not starting with a digit, separated by '/': e.g. m1 or plant/m1)")


def _print_score(recording: object, bag: Path | None, as_json: bool, *, complete: bool) -> None:
    """Score the run (written next to the bag); a stopped run that never reached its cut says so instead."""
    from hybridpos.report import print_score
    from hybridpos.scoring import score_recording

    try:
        score = score_recording(recording)  # type: ignore[arg-type]
    except BagError as exc:
        if complete:
            raise
        print(f"score: none ({exc})")
        return
    print_score(score, as_json=as_json, bag_path=bag)


def handle(args: argparse.Namespace) -> int:
    if not args.program.is_file():
        raise BadInputError(f"{args.program}: no such program file (see ros2_ws/programs/ or `hybridpos program`)")
    if args.foxglove is not None and args.engine == "batch":
        raise BadInputError("--foxglove serves the running ROS graph; the batch engine has none (use --engine ros, "
                            "or open the bag in Foxglove afterwards)")
    if args.foxglove is not None and not 0 < args.foxglove < 65536:
        raise BadInputError(f"--foxglove {args.foxglove}: not a TCP port (1-65535)")
    ros_only = [flag for flag, given in (("--namespace", args.namespace), ("--params-file", args.params_file),
                                         ("--ros-args", args.ros_args), ("--domain-id", args.domain_id is not None))
                if given]
    if ros_only and args.engine == "batch":
        raise BadInputError(f"{', '.join(ros_only)}: for the ROS graph's nodes; the batch engine has none "
                            "(use --engine ros)")
    check_namespace(args.namespace)
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise BadInputError(f"--domain-id {args.domain_id}: a ROS domain id is 0-232")
    if args.params_file is not None and not args.params_file.is_file():
        raise BadInputError(f"--params-file {args.params_file}: no such file")
    user_ros_args = [*(["--params-file", str(args.params_file.resolve())] if args.params_file else []),
                     *args.ros_args]
    config = config_from_args(args)
    settings = validate(StrategySettings(args.strategy, args.filter_order, args.cutoff_frequency_hz,
                                         model_dir=str(args.model_dir or ""),
                                         scanner_precompensation=args.scanner_precompensation), config)
    bag = None if args.no_bag else writable_file(args.bag or Path("bags") / (
        f"{args.program.stem}_{args.strategy}_{time.strftime('%Y%m%d-%H%M%S')}.mcap"), "--bag")
    if args.model_dir is None:
        from hybridpos.model_cache import ensure_models

        ensure_models(config, args.strategy)
    if args.engine == "ros":
        from compensator_node.registry import make_strategy

        make_strategy(settings, config)  # models are read and checked here, before any node starts (exit 2)
    if args.engine == "batch":
        from hybridpos import engine

        stopped = None
        try:
            result = engine.run(args.program, settings, config, interpreter=args.interpreter)
        except engine.StoppedRun as exc:  # a controlled stop: record and score what ran, then exit 1
            result, stopped = exc.result, exc
        print(f"batch engine: {result.cycles} cycles in {result.wall_time_s:.2f} s "
              f"({result.realtime_factor:.1f}x real time)")
        if bag is not None:
            from hybridpos.bagexport import write_bag

            write_bag(result.recording, bag, program_file=args.program, config=config)
            print(f"bag: {bag}")
        _print_score(result.recording, bag, args.json, complete=stopped is None)
        if stopped is not None:
            raise stopped
        return 0
    from hybridpos.bagio import load_recording
    from hybridpos.rosengine import run_ros

    live_view = None if args.foxglove is None else (args.foxglove_host, args.foxglove)
    if live_view:
        print(f"live view: Foxglove -> Open connection -> ws://{live_view[0]}:{live_view[1]}", flush=True)
    try:
        run = run_ros(args.program, settings, config, bag_path=bag, mode=args.mode, interpreter=args.interpreter,
                      live_view=live_view, namespace=args.namespace, user_ros_args=user_ros_args,
                      domain_id=args.domain_id)
    except RunFailed:
        if bag is not None and bag.is_file():  # the launcher closed the bag: score what was recorded
            print(f"bag: {bag}")
            _print_score(load_recording(bag), bag, args.json, complete=False)
        raise
    print(f"ROS graph: {run.cycles} cycles ({run.simulated_time_s:.3f} s simulated) in "
          f"{run.launch.wall_time_s:.2f} s wall, including start-up")
    if bag is None:  # no score: the outcome the recorder saw says whether the run was clean
        if run.outcome is not None:
            print(f"outcome {run.outcome[0]}" + (f": {run.outcome[1]}" if run.outcome[1] else ""))
        return 0
    print(f"bag: {bag}")
    _print_score(load_recording(bag), bag, args.json, complete=True)
    return 0
