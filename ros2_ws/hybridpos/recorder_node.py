"""The recorder process (DESIGN §8): the contract topics (or any others), raw, into one MCAP bag.

    hybridpos_recorder --out PATH | --no-write  [--end-stamp-ns N] [--program FILE] [--attach NAME=FILE]...
                       [--metadata KEY=VALUE]... [--all | --topics NAME...] [--ros-args ...]

Subscribes with the contract QoS and writes the serialized bytes as received (hybridpos.bagwriter).
`--all` adds every other topic of the graph as it appears, `--topics` records exactly the names given
(both include remapped contract topics; hybridpos.bagtopics). Run under a namespace (`-r __ns:=/m1`) it records
that machine's contract topics, /m1/machine/command and the rest, under those names, with the namespace in the
metadata (hybridpos.bagio reads them as the contract names). The program (`--program FILE`, else the
`program_file` of the graph's trajectory_node), the configuration (`--attach config=FILE`, else sim_node's
`config_file`) and compensator_node's strategy parameters are attached, the graph's ones as soon as the
nodes answer, so a bag recorded by hand is scored like one of `hybridpos run`.
With --end-stamp-ns N > 0 it exits 0 by itself, after closing the bag, once every topic of
contract.LAST_STAMP_TOPICS has delivered a message stamped >= N; SIGINT/SIGTERM also close the bag and
exit 0. When the bag cannot be written (disk full, file size limit, I/O error) it stops recording and exits
1 with one line naming the file, the error and the stamp; the bag is then cut (readable up to its last
complete chunk). The run's closing status (sim_node's last-cycle status, hybridpos.diagnostics.RUN_END) is
waited for at most CLOSING_WAIT_S after the last per-cycle message (/diagnostics is not per cycle), and before
closing a bag with an end stamp it writes the run's outcome (hybridpos.outcome: from the /diagnostics it
recorded and whether the end stamp was reached) into the bag's metadata. With --no-write it only watches for
the end stamp. `--outcome-out FILE` writes that outcome as JSON ({"outcome", "message"}) there too, with or
without a bag: a run without one still says whether it finished clean, degraded (a fault left out, a realtime
run behind the wall clock) or failed. `--executor events` (default) uses rclpy's
EventsExecutor: it records 1000 cycles/s at about a third of a core; `--executor single` (the
SingleThreadedExecutor fallback) needs about 0.55 core for 500 cycles/s.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.task import Future

from hybridpos import bagtopics, cdrread, contract
from hybridpos.bagwriter import (
    CONFIG_ATTACHMENT,
    END_STAMP_KEY,
    LATEST_STAMP,
    NAMESPACE_KEY,
    PROGRAM_ATTACHMENT,
    PROGRAM_NAME_KEY,
    BagWriter,
    media_type,
    message_stamp_ns,
)
from hybridpos.diagnostics import RUN_END_NAME
from hybridpos.graphfacts import GraphFacts
from hybridpos.nodebase import freeze_heap, spin_until_done
from hybridpos.outcome import OUTCOME_KEY, OUTCOME_MESSAGE_KEY, run_outcome
from hybridpos.recording import Diagnostic
from hybridpos.rosio import msg_class, qos_profile

NODE_NAME = "hybridpos_recorder"
DISCOVERY_PERIOD_S = 0.5
CLOSING_WAIT_S = 2.0  # how long the recorder waits for the closing status after the last per-cycle message


class RecorderNode(Node):
    """Hands every message to `sink(topic, data, receive_time_ns) -> stamp_ns` (new topics first to
    `on_topic(topic)`); `finished` completes once each topic of contract.LAST_STAMP_TOPICS recorded has
    delivered a stamp >= end_stamp_ns (never when it is 0) and the closing status came (or CLOSING_WAIT_S
    passed). `wanted` is None for the contract topics, a set of names for --topics; `everything` adds each
    other topic of the graph (--all). `statuses` keeps every /diagnostics status, for the outcome."""

    def __init__(self, sink: Callable[[str, bytes, int], int], on_topic: Callable[[contract.Topic], None],
                 end_stamp_ns: int, wanted: set[str] | None = None, everything: bool = False) -> None:
        super().__init__(NODE_NAME)
        self._sink, self._on_topic = sink, on_topic
        self._end_stamp_ns = end_stamp_ns
        self._wanted, self._everything = wanted, everything
        self._topics: dict[str, contract.Topic] = {}
        self._refused: set[str] = set()
        self.finished = Future()  # the last stamp, or the OSError that stopped the writing
        self.statuses: list[Diagnostic] = []
        self._last_stamp: int | None = None  # set once every topic waited for reached the end stamp
        self._closing_deadline = 0.0
        self._closed_by_sim = False
        self._waiting: set[str] = set()
        for topic in contract.TOPICS if wanted is None else [contract.TOPICS_BY_NAME[n] for n in wanted
                                                              if n in contract.TOPICS_BY_NAME]:
            self._record(dataclasses.replace(topic, name=self.resolve_topic_name(topic.relative)))
        if wanted is not None or everything:
            self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self.create_timer(0.05, self._maybe_finish)

    def _record(self, topic: contract.Topic) -> None:
        self._topics[topic.name] = topic
        self._on_topic(topic)
        if self._end_stamp_ns > 0 and bagtopics.contract_topic(topic.name) in contract.LAST_STAMP_TOPICS:
            self._waiting.add(topic.name)
        self.create_subscription(msg_class(topic.type_name), topic.name, partial(self._on_message, topic.name),
                                 qos_profile(topic.qos), raw=True)

    def _discover(self) -> None:
        """Subscribe to the graph's topics that are wanted and not recorded yet (their type from the graph)."""
        for name, types in self.get_topic_names_and_types():
            if name in self._topics or name in self._refused or not (self._everything or name in (self._wanted or ())):
                continue
            offers = [bagtopics.QosSpec(reliable=i.qos_profile.reliability == ReliabilityPolicy.RELIABLE,
                                        transient_local=i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL)
                      for i in self.get_publishers_info_by_topic(name)]
            try:
                topic = bagtopics.recorded_topic(name, types[0], offers)
                msg_class(topic.type_name)
            except (KeyError, ImportError, AttributeError):
                self._refused.add(name)
                self.get_logger().warning(f"not recording {name}: type {types[0]} has no definition here")
                continue
            self.get_logger().info(f"recording {name} ({topic.type_name})")
            self._record(topic)

    def _on_message(self, topic: str, data: bytes) -> None:
        if self.finished.done():
            return
        try:
            stamp = self._sink(topic, data, time.time_ns())
        except OSError as exc:  # disk full, file too large, I/O error: the bag ends here
            self.finished.set_result(WriteFailed(f"{topic} stamp {stamp_of(self._topics[topic], data)} ns", exc))
            return
        if topic == contract.DIAGNOSTICS.name:
            new = [Diagnostic(d.stamp_ns, d.hardware_id, d.level, d.name, d.message, d.values)
                   for d in cdrread.diagnostic_array(data)]
            self.statuses += new
            self._closed_by_sim |= any(d.name == RUN_END_NAME and d.stamp_ns >= self._end_stamp_ns for d in new)
        if stamp >= self._end_stamp_ns and topic in self._waiting:
            self._waiting.discard(topic)
            if not self._waiting:
                self._last_stamp, self._closing_deadline = stamp, time.monotonic() + CLOSING_WAIT_S
        self._maybe_finish()

    def _maybe_finish(self) -> None:
        if self._last_stamp is None or self.finished.done():
            return
        if self._closed_by_sim or time.monotonic() > self._closing_deadline:
            self.finished.set_result(self._last_stamp)


@dataclass(frozen=True)
class WriteFailed:
    """The bag could not be written: where (the message's topic and stamp, or closing) and the error."""

    where: str
    error: OSError

    def message(self, out: Path) -> str:
        return (f"cannot write {out} ({self.error.strerror or self.error}) at {self.where}; recording stopped, "
                "the bag is cut after its last complete chunk")


def _pairs(values: list[str], flag: str, parser: argparse.ArgumentParser) -> dict[str, str]:
    out = {}
    for item in values:
        key, sep, value = item.partition("=")
        if not sep or not key:
            parser.error(f"{flag} expects NAME=VALUE, got {item!r}")
        out[key] = value
    return out


def parse_args(argv: list[str]) -> tuple[argparse.Namespace, dict[str, tuple[bytes, str]], dict[str, str]]:
    """Options (ROS arguments removed), attachments {name: (bytes, media type)} and metadata."""
    parser = argparse.ArgumentParser(prog=NODE_NAME, description=__doc__.splitlines()[0])
    out = parser.add_mutually_exclusive_group(required=True)
    out.add_argument("--out", type=Path, metavar="PATH", help="the .mcap bag to write")
    out.add_argument("--no-write", action="store_true", help="write nothing, only watch for the end stamp")
    parser.add_argument("--end-stamp-ns", type=int, default=0, metavar="N",
                        help="exit once every per-cycle topic reached stamp N ns (0: run until stopped)")
    parser.add_argument("--program", type=Path, metavar="FILE",
                        help="the G-code program to attach (default: the graph's trajectory_node program_file)")
    parser.add_argument("--attach", action="append", default=[], metavar="NAME=FILE", help="attach a file")
    parser.add_argument("--metadata", action="append", default=[], metavar="KEY=VALUE", help="metadata entry")
    parser.add_argument("--outcome-out", type=Path, metavar="FILE",
                        help="write the run's outcome there as JSON (needs --end-stamp-ns)")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--all", action="store_true", help="also every other topic of the graph, as it appears")
    which.add_argument("--topics", nargs="+", metavar="NAME", help="exactly these topics (remapped ones too)")
    parser.add_argument("--executor", choices=EXECUTORS, default="events",
                        help="rclpy executor: events (rclpy.experimental.EventsExecutor) or single (default)")
    args = parser.parse_args(argv)
    if args.end_stamp_ns < 0:
        parser.error(f"--end-stamp-ns must be >= 0, got {args.end_stamp_ns}")
    metadata = _pairs(args.metadata, "--metadata", parser)
    files = _pairs(args.attach, "--attach", parser)
    if args.program is not None:
        files = {PROGRAM_ATTACHMENT: str(args.program), **files}
    attachments = {}
    for name, file in files.items():
        try:
            attachments[name] = (Path(file).read_bytes(), media_type(file))
        except OSError as exc:
            flag = "--program" if name == PROGRAM_ATTACHMENT and args.program is not None else f"--attach {name}="
            parser.error(f"{flag}{'' if flag.endswith('=') else ' '}{file}: cannot read the file ({exc.strerror})")
        if name == PROGRAM_ATTACHMENT:
            metadata.setdefault(PROGRAM_NAME_KEY, Path(file).name)
    return args, attachments, metadata


EXECUTORS = ("events", "single")


def make_executor(kind: str) -> Any:
    """rclpy's EventsExecutor for "events" (falling back when it is missing), else SingleThreadedExecutor."""
    if kind == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            return SingleThreadedExecutor()
        return EventsExecutor()
    return SingleThreadedExecutor()


def stamp_of(topic: contract.Topic, data: bytes) -> int:
    """A message's stamp where its topic keeps one (0 for a latched or foreign topic)."""
    offset = topic.stamp_offset
    return 0 if offset is None or offset == LATEST_STAMP else message_stamp_ns(data, offset)


def _watch_only(topics: dict[str, contract.Topic]) -> Callable[[str, bytes, int], int]:
    """The sink of --no-write: the stamp of each message."""
    return lambda topic, data, _receive_time_ns: stamp_of(topics[topic], data)


def main(argv: list[str] | None = None) -> int:
    full = sys.argv if argv is None else [NODE_NAME, *argv]
    args, attachments, metadata = parse_args(rclpy.utilities.remove_ros_args(full)[1:])
    if args.end_stamp_ns > 0:  # where the run ends: scoring tells a complete run by it
        metadata.setdefault(END_STAMP_KEY, str(args.end_stamp_ns))
    writer = None
    if not args.no_write:
        try:
            writer = BagWriter(args.out, topics=(), metadata=metadata)
            for name, (data, kind) in attachments.items():
                writer.attach(name, data, kind)
        except OSError as exc:
            print(f"{NODE_NAME}: error: cannot write {args.out} ({exc.strerror})", file=sys.stderr)
            return 2
    node = None
    failed: WriteFailed | None = None
    seen: dict[str, contract.Topic] = {}

    def on_topic(topic: contract.Topic) -> None:
        seen[topic.name] = topic
        if writer is not None:
            writer.add_topic(topic)

    try:
        rclpy.init(args=full)
        node = RecorderNode(writer.write if writer else _watch_only(seen), on_topic, args.end_stamp_ns,
                            set(args.topics) if args.topics else None, args.all)
        if writer is not None and node.get_namespace() != "/":
            writer.add_metadata({NAMESPACE_KEY: node.get_namespace()})
        facts = GraphFacts(node, writer, need_program=PROGRAM_ATTACHMENT not in attachments,
                           need_config=CONFIG_ATTACHMENT not in attachments,
                           need_strategy="strategy" not in metadata) if writer else None
        executor = make_executor(args.executor)
        executor.add_node(node)
        freeze_heap()
        node.get_logger().info(f"recording {len(seen)} topics{' and the graph' if args.all else ''} to "
                               f"{args.out or 'nowhere (--no-write)'}"
                               + (f" until stamp {args.end_stamp_ns} ns" if args.end_stamp_ns else ""))
        # Bounded spins: EventsExecutor.spin() busy-waits and misses the shutdown (rclpy 7.1).
        spin_until_done(executor, node.finished)
        if node.finished.done() and isinstance(node.finished.result(), WriteFailed):
            failed = node.finished.result()
        elif facts is not None:
            facts.finish(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        outcome = None  # a run with an end: did it get there?
        if node is not None and args.end_stamp_ns > 0 and failed is None:
            outcome = run_outcome(node.statuses, node.finished.done())
        if outcome is not None and args.outcome_out is not None:
            try:
                args.outcome_out.write_text(json.dumps({"outcome": outcome[0], "message": outcome[1]}))
            except OSError as exc:  # the bag still closes
                print(f"{NODE_NAME}: warning: cannot write {args.outcome_out} ({exc.strerror or exc})",
                      file=sys.stderr, flush=True)
        if writer is not None and failed is not None:
            writer.abandon()
        elif writer is not None:
            try:
                if outcome is not None:
                    writer.add_metadata({OUTCOME_KEY: outcome[0],
                                         **({OUTCOME_MESSAGE_KEY: outcome[1]} if outcome[1] else {})})
                writer.close()
            except OSError as exc:  # the last chunk or the summary could not be written
                failed = WriteFailed("closing the bag", exc)
                writer.abandon()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if failed is not None:
        print(f"{NODE_NAME}: error: {failed.message(args.out)}", file=sys.stderr, flush=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
