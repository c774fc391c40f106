"""`hybridpos replay BAG --node NODE [--rate R] [--out PATH] [--ros-args ...]`: re-run one node on a bag."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hybridpos import contract


def handle(args: argparse.Namespace) -> int:
    from hybridpos.output_path import writable_file
    from hybridpos.replay import default_out_path, replay

    if not args.bag.is_file():
        from hybridpos.errors import BagError

        raise BagError(f"{args.bag}: " + ("is a directory; give the path of an .mcap file" if args.bag.is_dir()
                                           else "no such bag file"))
    out = writable_file(args.out or default_out_path(args.bag, args.node), "--out")
    mode = "lockstep" if args.rate is None else f"open loop at {args.rate:g}x real time"
    print(f"replaying {args.bag} into {args.node} ({mode}) -> {out}")

    shown = [0]

    def progress(k: int, cycles: int) -> None:  # every 1000 cycles (trajectory_node's steps may skip some)
        if k // 1000 > shown[0] // 1000 or k == cycles:
            shown[0] = k
            print(f"  cycle {k}/{cycles}", file=sys.stderr, flush=True)

    result = replay(args.bag, args.node, out_path=out, rate=args.rate, user_ros_args=args.ros_args,
                    timeout_s=args.timeout_s, progress=progress)
    print(f"{result.cycles} cycles in {result.wall_time_s:.2f} s; "
          + ", ".join(f"{name}: {n} messages" for name, n in result.replayed.items()))
    print(f"bag: {result.out_path}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "replay", help="re-run one node on a recorded bag (lockstep) and record its outputs",
        description="Start NODE in a private ROS domain with the recorded parameters and its outputs under "
                    "/replay/..., publish the recorded inputs cycle by cycle (with /clock), wait for the node's "
                    "answer to each cycle, and write a new bag with the recorded topics and the /replay/... ones. "
                    "--rate R replays open loop at R x real time (for viewing). Exit 1 when the node stops "
                    "answering (the message names the stamp), 2 when the bag cannot drive the node.")
    p.add_argument("bag", type=Path, metavar="BAG", help="an MCAP bag of a run (hybridpos run ... --bag)")
    p.add_argument("--node", choices=contract.NODES, default=contract.COMPENSATOR,
                   help="the node to re-run (default: compensator_node)")
    p.add_argument("--rate", type=float, help="open loop: publish at RATE x real time without waiting")
    p.add_argument("--out", type=Path, help="the new bag (default: BAG's stem + _replay_NODE.mcap)")
    p.add_argument("--timeout-s", type=float, help="wait this long for each cycle's answer (default: the "
                   "recorded timing.lockstep_timeout_s; the first cycle's at least its startup_timeout_s)")
    p.add_argument("--ros-args", nargs=argparse.REMAINDER, default=[], metavar="ARG",
                   help="ROS arguments for the node, after the restored ones (e.g. -p strategy:=none)")
    p.set_defaults(func=handle)
