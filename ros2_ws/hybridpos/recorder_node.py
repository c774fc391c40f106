"""The recorder process (DESIGN §8): every contract topic, raw, into one MCAP bag.

    hybridpos_recorder --out PATH | --no-write  [--end-stamp-ns N] [--attach NAME=FILE]... \
                       [--metadata KEY=VALUE]... [--ros-args ...]

Subscribes with the contract QoS and writes the serialized bytes as received (hybridpos.bagwriter).
With --end-stamp-ns N > 0 it exits 0 by itself, after closing the bag, once every per-cycle topic has
delivered a message stamped >= N; SIGINT/SIGTERM also close the bag and exit 0. When the bag cannot be
written (disk full, file size limit, I/O error) it stops recording and exits 1 with one line naming the
file, the error and the stamp; the bag is then cut (readable up to its last complete chunk). With --no-write it only
watches for the end stamp. Attaching `program=FILE` also records metadata program_name = FILE's name.
`--executor events` (default) uses rclpy's EventsExecutor: it records 1000 cycles/s at about a third of a
core; `--executor single` (the SingleThreadedExecutor fallback) needs about 0.55 core for 500 cycles/s.
"""

from __future__ import annotations

import argparse
import mimetypes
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
from rclpy.task import Future

from hybridpos import contract
from hybridpos.bagwriter import PROGRAM_ATTACHMENT, PROGRAM_NAME_KEY, BagWriter, header_stamp_ns
from hybridpos.nodebase import spin_until_done
from hybridpos.rosio import qos_profile, topic_class

NODE_NAME = "hybridpos_recorder"


class RecorderNode(Node):
    """Hands every contract message to `sink(topic, data, receive_time_ns) -> stamp_ns`; `finished`
    completes once each per-cycle topic has delivered a stamp >= end_stamp_ns (never when it is 0)."""

    def __init__(self, sink: Callable[[str, bytes, int], int], end_stamp_ns: int) -> None:
        super().__init__(NODE_NAME)
        self._sink = sink
        self._end_stamp_ns = end_stamp_ns
        self._waiting = {t.name for t in contract.PER_CYCLE_TOPICS} if end_stamp_ns > 0 else set()
        self.finished = Future()  # the last stamp, or the OSError that stopped the writing
        for topic in contract.TOPICS:
            self.create_subscription(topic_class(topic), topic.name, partial(self._on_message, topic.name),
                                     qos_profile(topic.qos), raw=True)

    def _on_message(self, topic: str, data: bytes) -> None:
        if self.finished.done():
            return
        try:
            stamp = self._sink(topic, data, time.time_ns())
        except OSError as exc:  # disk full, file too large, I/O error: the bag ends here
            self.finished.set_result(WriteFailed(f"{topic} stamp {header_stamp_ns(data)} ns", exc))
            return
        if stamp >= self._end_stamp_ns and topic in self._waiting:
            self._waiting.discard(topic)
            if not self._waiting:
                self.finished.set_result(stamp)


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
    parser.add_argument("--attach", action="append", default=[], metavar="NAME=FILE", help="attach a file")
    parser.add_argument("--metadata", action="append", default=[], metavar="KEY=VALUE", help="metadata entry")
    parser.add_argument("--executor", choices=EXECUTORS, default="events",
                        help="rclpy executor: events (rclpy.experimental.EventsExecutor) or single (default)")
    args = parser.parse_args(argv)
    if args.end_stamp_ns < 0:
        parser.error(f"--end-stamp-ns must be >= 0, got {args.end_stamp_ns}")
    metadata = _pairs(args.metadata, "--metadata", parser)
    attachments = {}
    for name, file in _pairs(args.attach, "--attach", parser).items():
        try:
            attachments[name] = (Path(file).read_bytes(), mimetypes.guess_type(file)[0] or "text/plain")
        except OSError as exc:
            parser.error(f"--attach {name}={file}: cannot read the file ({exc.strerror})")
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


def main(argv: list[str] | None = None) -> int:
    full = sys.argv if argv is None else [NODE_NAME, *argv]
    args, attachments, metadata = parse_args(rclpy.utilities.remove_ros_args(full)[1:])
    writer = None
    if not args.no_write:
        try:
            writer = BagWriter(args.out, metadata=metadata)
            for name, (data, media_type) in attachments.items():
                writer.attach(name, data, media_type)
        except OSError as exc:
            print(f"{NODE_NAME}: error: cannot write {args.out} ({exc.strerror})", file=sys.stderr)
            return 2
    node = None
    failed: WriteFailed | None = None
    try:
        rclpy.init(args=full)
        node = RecorderNode(writer.write if writer else lambda _t, data, _r: header_stamp_ns(data),
                            args.end_stamp_ns)
        executor = make_executor(args.executor)
        executor.add_node(node)
        node.get_logger().info(f"recording {len(contract.TOPICS)} topics to {args.out or 'nowhere (--no-write)'}"
                               + (f" until stamp {args.end_stamp_ns} ns" if args.end_stamp_ns else ""))
        # Bounded spins: EventsExecutor.spin() busy-waits and misses the shutdown (rclpy 7.1).
        spin_until_done(executor, node.finished)
        if node.finished.done() and isinstance(node.finished.result(), WriteFailed):
            failed = node.finished.result()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if writer is not None and failed is not None:
            writer.abandon()
        elif writer is not None:
            try:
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
