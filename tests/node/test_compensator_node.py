"""compensator_node in-process: exact-stamp matching, the strategy core's output, never tcp_true."""

from __future__ import annotations

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState

from compensator_node.node import CompensatorNode
from compensator_node.registry import make_strategy
from compensator_node.strategy import SensorFrame, StrategySettings
from hybridpos import contract
from hybridpos.config import load_config
from hybridpos.pva import Pva, PvaSegment
from hybridpos.rosio import msg_to_pva, pva_to_msg, qos_profile, to_time, topic_class
from tests.conftest import consumer_peers, spin_until

T_NS = 1_000_000


def _setpoint(k: int) -> PvaSegment:
    v = np.array([0.35, -0.1, 0.0])
    return PvaSegment(k * T_NS, 1e-3, Pva(v * k * 1e-3, v, np.zeros(3)), Pva(v * (k + 1) * 1e-3, v, np.zeros(3)))


def _sensor_msgs(k: int) -> dict[str, object]:
    stamp = to_time(k * T_NS)
    scale = JointState(name=list(contract.AXES), position=[0.0, 0.0, 0.0], velocity=[0.0, 0.0, 0.0])
    scale.header.stamp = stamp
    imu = Imu()
    imu.header.stamp = stamp
    imu.linear_acceleration.z = 9.81
    current = JointState(name=list(contract.AXES), effort=[0.0, 0.0, 0.0])
    current.header.stamp = stamp
    return {contract.LINEAR_SCALE.name: scale, contract.ACCELEROMETER.name: imu, contract.DRIVE_CURRENT.name: current}


def test_frequency_split_node_publishes_the_core_output_matched_by_stamp(ros_context: object) -> None:
    node = CompensatorNode(context=ros_context, parameter_overrides=[
        Parameter("strategy", value="frequency_split"), Parameter("cutoff_frequency_hz", value=3.0)])
    peer = Node("peer", context=ros_context)
    pubs = {t.name: peer.create_publisher(topic_class(t), t.name, qos_profile(t.qos))
            for t in (contract.SETPOINT, *contract.SENSOR_TOPICS)}
    got: dict[str, list[PvaSegment]] = {contract.MACHINE_COMMAND.name: [], contract.SCANNER_COMMAND.name: []}
    consumers = consumer_peers(ros_context, (contract.MACHINE_COMMAND, contract.SCANNER_COMMAND),
                               lambda topic, m: got[topic].append(msg_to_pva(m)))
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (node, peer, *consumers):
        executor.add_node(n)
    spin_until(executor, lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()) and node.outputs_matched)
    # sensors of each cycle arrive before the setpoint, in a different order each time: matching is by stamp
    for k in range(20):
        for name, msg in _sensor_msgs(k).items():
            pubs[name].publish(msg)
        pubs[contract.SETPOINT.name].publish(pva_to_msg(_setpoint(k), contract.AXES))
    spin_until(executor, lambda: all(len(v) == 20 for v in got.values()))

    reference = make_strategy(StrategySettings("frequency_split", 1, 3.0), load_config())
    frame = SensorFrame(0, np.zeros(3), np.zeros(3), np.array([0, 0, 9.81]), np.zeros(3))
    for k in range(20):
        axes, scanner = reference.step(_setpoint(k), frame)
        machine_msg, scanner_msg = got[contract.MACHINE_COMMAND.name][k], got[contract.SCANNER_COMMAND.name][k]
        assert machine_msg.t0_ns == k * T_NS
        np.testing.assert_array_equal(machine_msg.end.p, axes.end.p)
        np.testing.assert_array_equal(scanner_msg.end.p, scanner.end.p)
    node.destroy_node()
    peer.destroy_node()


def test_compensator_never_subscribes_to_tcp_true(ros_context: object) -> None:
    node = CompensatorNode(context=ros_context)
    topics = {s.topic_name for s in node.subscriptions}
    assert contract.TCP_TRUE.name not in topics
    assert {contract.SETPOINT.name, *(t.name for t in contract.SENSOR_TOPICS)} <= topics
    node.destroy_node()
