"""sim_node in-process: start-up matching, one cycle per command, gaps and bad values end the run."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from hybridpos import contract
from hybridpos.errors import HybridposError, LockstepError
from hybridpos.pva import PvaSegment
from hybridpos.rosio import from_time, pva_to_msg, qos_profile, topic_class
from sim_node.node import SimNode
from tests.conftest import consumer_peers, spin_until

T_NS = 1_000_000


class Harness:
    """A peer node that subscribes to every sensor topic (as the contract consumers would) and commands."""

    def __init__(self, context: object) -> None:
        self.sim = SimNode(context=context, parameter_overrides=[Parameter("stop_time_s", value=0.01),
                                                           Parameter("max_lag_cycles", value=50)])
        self.peer = Node("peer", context=context)
        outputs = tuple(t for t in contract.topics_published_by(contract.SIM) if t.per_cycle)
        self.stamps: dict[str, list[int]] = {t.name: [] for t in outputs}
        consumers = consumer_peers(context, outputs, lambda n, m: self.stamps[n].append(
            from_time(m.clock if n == contract.CLOCK.name else m.header.stamp)))
        self.command = self.peer.create_publisher(topic_class(contract.MACHINE_COMMAND), contract.MACHINE_COMMAND.name,
                                                  qos_profile(contract.MACHINE_COMMAND.qos))
        self.executor = SingleThreadedExecutor(context=context)
        for n in (self.sim, self.peer, *consumers):
            self.executor.add_node(n)

    def send(self, k: int, p: np.ndarray | None = None) -> None:
        segment = PvaSegment.hold(k * T_NS, 1e-3, np.zeros(3) if p is None else p)
        self.command.publish(pva_to_msg(segment, contract.AXES))


def test_cycle_zero_waits_for_subscribers_then_one_cycle_per_command(ros_context: object) -> None:
    h = Harness(ros_context)
    spin_until(h.executor, lambda: all(len(s) >= 1 for s in h.stamps.values()))
    assert all(s == [0] for s in h.stamps.values()), h.stamps
    spin_until(h.executor, lambda: h.command.get_subscription_count() >= 1)
    for k in range(3):
        h.send(k)
    spin_until(h.executor, lambda: all(len(s) == 4 for s in h.stamps.values()))
    assert h.stamps[contract.LINEAR_SCALE.name] == [0, T_NS, 2 * T_NS, 3 * T_NS]


def test_a_gap_in_the_commands_is_a_lockstep_error(ros_context: object) -> None:
    h = Harness(ros_context)
    spin_until(h.executor, lambda: h.command.get_subscription_count() >= 1 and h.sim.outputs_matched)
    h.send(0)
    h.send(2)
    spin_until(h.executor, h.sim.stopped.done)
    with pytest.raises(LockstepError, match=r"gap on /machine/command: got stamp 2000000 ns"):
        raise h.sim.stopped.result()


def test_non_finite_command_stops_with_a_message_naming_topic_and_stamp(ros_context: object) -> None:
    h = Harness(ros_context)
    spin_until(h.executor, lambda: h.command.get_subscription_count() >= 1 and h.sim.outputs_matched)
    h.send(0, np.array([np.nan, 0.0, 0.0]))
    spin_until(h.executor, h.sim.stopped.done)
    with pytest.raises(HybridposError, match=r"non-finite value on /machine/command stamped 0 ns"):
        raise h.sim.stopped.result()
