"""The live view (`hybridpos run ... --foxglove [PORT]`): the running graph over the Foxglove WebSocket protocol.

    hybridpos_live_view [--host 127.0.0.1] [--port 8765] [--ros-args ...]

A process beside the recorder: it subscribes raw (serialized) to every contract topic and forwards the CDR
bytes with the bags' `ros2msg` schemas (hybridpos.bagwriter.message_definitions) through foxglove-sdk's
WebSocket server, so Foxglove decodes the live graph as it decodes a bag. Messages carry their sim-time
stamp as log time and the server's time is /clock (the `time` capability). The latched topics
(robot_description, /tf_static, /trajectory/path) are sent again to each client that subscribes later.
The per-cycle topics are read best effort: a slow viewer drops messages, the graph never waits for it.
In Foxglove: Open connection → Foxglove WebSocket → ws://127.0.0.1:8765 (the layout:
ros2_ws/config/foxglove_layout.json).
"""

from __future__ import annotations

import argparse
import sys
from functools import partial
from typing import Any

import foxglove
import rclpy
from foxglove.websocket import Capability, ServerListener
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.task import Future

from hybridpos import contract
from hybridpos.bagwriter import message_definitions, message_stamp_ns
from hybridpos.cli_options import LIVE_VIEW_HOST, LIVE_VIEW_PORT
from hybridpos.nodebase import spin_until_done
from hybridpos.recorder_node import make_executor
from hybridpos.rosio import qos_profile, topic_class

NODE_NAME = "hybridpos_live_view"
VIEWER_DEPTH = 100
LATCHED = frozenset(t.name for t in contract.TOPICS if t.qos == contract.LATCHED_QOS)


def viewer_qos(topic: contract.Topic) -> contract.QosSpec:
    """Best effort and volatile for the per-cycle topics; the contract's QoS (latched, events) otherwise."""
    if topic.per_cycle:
        return contract.QosSpec(reliable=False, depth=VIEWER_DEPTH, transient_local=False)
    return topic.qos


def channels() -> dict[str, foxglove.Channel]:
    """One Foxglove channel per contract topic: CDR messages, the bags' ros2msg schema."""
    schemas = message_definitions(t.type_name for t in contract.TOPICS)
    return {t.name: foxglove.Channel(t.name, message_encoding="cdr", schema=foxglove.Schema(
        name=t.type_name, encoding="ros2msg", data=schemas[t.type_name].encode())) for t in contract.TOPICS}


class LiveViewNode(Node):
    """Forwards every contract message to its Foxglove channel; keeps the last message of latched topics."""

    def __init__(self, server: foxglove.WebSocketServer, channels: dict[str, foxglove.Channel]) -> None:
        super().__init__(NODE_NAME)
        self._server, self.channels = server, channels
        self.latched: dict[str, tuple[bytes, int]] = {}
        self._latest_ns = 0
        for topic in contract.TOPICS:
            self.create_subscription(topic_class(topic), topic.relative, partial(self._on_message, topic),
                                     qos_profile(viewer_qos(topic)), raw=True)

    def _on_message(self, topic: contract.Topic, data: bytes) -> None:
        stamp = self._latest_ns if topic.stamp_offset is None else message_stamp_ns(data, topic.stamp_offset)
        self._latest_ns = max(self._latest_ns, stamp)
        if topic.name in LATCHED:
            self.latched[topic.name] = (data, stamp)
        if topic is contract.CLOCK:
            self._server.broadcast_time(stamp)
        self.channels[topic.name].log(data, log_time=stamp)


class Latch(ServerListener):
    """Sends the last message of a latched topic to a client that subscribes to it."""

    def __init__(self) -> None:
        self.node: LiveViewNode | None = None

    def on_subscribe(self, client: Any, channel: Any) -> None:
        if self.node is not None and channel.topic in self.node.latched:
            data, stamp = self.node.latched[channel.topic]
            self.node.channels[channel.topic].log(data, log_time=stamp, sink_id=client.id)


def main(argv: list[str] | None = None) -> int:
    full = sys.argv if argv is None else [NODE_NAME, *argv]
    parser = argparse.ArgumentParser(prog=NODE_NAME, description=__doc__.splitlines()[0])
    parser.add_argument("--host", default=LIVE_VIEW_HOST, help=f"address to bind (default: {LIVE_VIEW_HOST})")
    parser.add_argument("--port", type=int, default=LIVE_VIEW_PORT, help=f"TCP port (default: {LIVE_VIEW_PORT})")
    args = parser.parse_args(rclpy.utilities.remove_ros_args(full)[1:])
    latch, topics = Latch(), channels()  # the channels first: a client sees them all when it connects
    try:
        server = foxglove.start_server(name="hybridpos", host=args.host, port=args.port, server_listener=latch,
                                       capabilities=[Capability.Time], supported_encodings=["cdr"])
    except RuntimeError as exc:
        print(f"{NODE_NAME}: error: cannot serve on {args.host}:{args.port} ({exc})", file=sys.stderr)
        return 2
    node = None
    try:
        rclpy.init(args=full)
        node = latch.node = LiveViewNode(server, topics)
        executor = make_executor("events")
        executor.add_node(node)
        node.get_logger().info(f"live view on ws://{args.host}:{server.port} ({len(node.channels)} topics)")
        spin_until_done(executor, Future())  # until SIGINT/SIGTERM
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        server.stop()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
