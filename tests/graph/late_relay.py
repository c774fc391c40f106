"""Test fixture of the ROS engine: republish a contract topic N messages late, raw.

    python -m tests.graph.late_relay TOPIC SOURCE N

Subscribes to SOURCE (where the publishing node was remapped to publish TOPIC) and publishes each message on TOPIC
once N later ones have arrived. The publisher waits for its contract consumers and the recorder, so the relay
subscribes twice. In lockstep a topic N cycles late starves its consumer: the graph must stop with a lockstep
timeout naming the topic and stamp, not hang.
"""

from __future__ import annotations

import sys
from collections import deque

import rclpy
from rclpy.executors import ExternalShutdownException

from hybridpos import contract
from hybridpos.rosio import qos_profile, topic_class


def main(argv: list[str]) -> None:
    name, source, cycles = argv[0], argv[1], int(argv[2])
    topic = contract.TOPICS_BY_NAME[name]
    rclpy.init()
    node = rclpy.create_node("late_relay")
    held: deque[bytes] = deque()
    pub = node.create_publisher(topic_class(topic), name, qos_profile(topic.qos))

    def relay(data: bytes) -> None:
        held.append(data)
        if len(held) > cycles:
            pub.publish(held.popleft())

    for callback in (relay, lambda data: None):  # two matches: the node's consumer and the recorder
        node.create_subscription(topic_class(topic), source, callback, qos_profile(topic.qos), raw=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main(sys.argv[1:])
