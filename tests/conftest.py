"""Shared test fixtures. ROS tests get a private ROS_DOMAIN_ID (a lease, as runs do) and DDS on the loopback
interface only (the launcher's environment: discovery on this host, every socket on 127.0.0.1), and wait on
conditions with deadlines, never blindly."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator

import pytest

from hybridpos.launcher import loopback_dds_environment

os.environ.update(loopback_dds_environment())  # before any participant: Fast DDS reads its profiles once
os.environ.pop("ROS_LOCALHOST_ONLY", None)


_LEASES: list[object] = []


@pytest.fixture
def ros_context() -> Iterator[object]:
    """An rclpy Context of its own in a private domain."""
    import rclpy
    from rclpy.context import Context

    from hybridpos.launcher import DomainLease

    lease = DomainLease()  # held to the end of the session: the next test gets another domain, so nothing
    _LEASES.append(lease)  # left alive by this one (a transient-local writer, say) can reach it
    context = Context()
    rclpy.init(context=context, domain_id=lease.domain_id)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def spin_until(executor: object, condition: Callable[[], bool], timeout_s: float = 10.0) -> None:
    """Spin `executor` until `condition()` holds; fail the test at the deadline."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"condition not met within {timeout_s} s")
        executor.spin_once(timeout_sec=0.01)


def consumer_peers(context: object, topics: tuple, on_message: Callable[[str, object], None]) -> list[object]:
    """Stand-ins for the contract consumers of `topics`: one node per consumer, named as the real one
    (publishers wait for their consumers by name), subscribed to its topics; `on_message(topic, msg)`."""
    from rclpy.node import Node

    from hybridpos.rosio import qos_profile, topic_class

    peers: dict[str, Node] = {}
    for topic in topics:
        for name in topic.consumers:
            peer = peers.setdefault(name, Node(name, context=context))
            peer.create_subscription(topic_class(topic), topic.name, lambda m, t=topic.name: on_message(t, m),
                                     qos_profile(topic.qos))
    return list(peers.values())
