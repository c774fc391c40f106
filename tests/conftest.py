"""Shared test fixtures. ROS tests get a private ROS_DOMAIN_ID (a lease, as runs do) and DDS on the loopback
interface only (the launcher's environment: discovery on this host, every socket on 127.0.0.1), and wait on
conditions with deadlines, never blindly.

Hypothesis profiles, chosen by HYPOTHESIS_PROFILE: `ci` (the default) is derandomised, so every run tries the
same examples and a failure reproduces by re-running; `explore` draws new examples from a seed printed in the
test header (re-run a failure with `--hypothesis-seed=N`). Both keep no example database and print the
reproduction blob (`@reproduce_failure`) of a failure."""

from __future__ import annotations

import os
import random
import time
from collections.abc import Callable, Iterator

import pytest
from hypothesis import settings

from hybridpos.launcher import loopback_dds_environment

os.environ.update(loopback_dds_environment())  # before any participant: Fast DDS reads its profiles once
os.environ.pop("ROS_LOCALHOST_ONLY", None)

HYPOTHESIS_PROFILES = {"ci": {"derandomize": True}, "explore": {"derandomize": False}}
for _name, _values in HYPOTHESIS_PROFILES.items():
    settings.register_profile(_name, database=None, print_blob=True, **_values)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.hookimpl(tryfirst=True)  # before hypothesis's own pytest_configure reads --hypothesis-seed
def pytest_configure(config: pytest.Config) -> None:
    if not settings.default.derandomize and config.getoption("hypothesis_seed") is None:
        config.option.hypothesis_seed = str(random.SystemRandom().getrandbits(32))


def pytest_report_header(config: pytest.Config) -> str:
    seed = "derandomised" if settings.default.derandomize else f"seed {config.getoption('hypothesis_seed')}"
    return f"hypothesis profile {settings.get_current_profile_name()!r}: {seed}"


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
