"""compensator_node in-process: exact-stamp matching whatever the arrival order, the strategy core's output
published as it is, never tcp_true."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState

from compensator_node import node as compensator_node
from compensator_node import registry
from compensator_node.fault_monitor import FaultEvent
from compensator_node.node import CompensatorNode
from compensator_node.strategy import SensorFrame
from hybridpos import contract
from hybridpos.pva import Pva, PvaSegment
from hybridpos.rawio import stamp_of
from hybridpos.rosio import msg_to_pva, pva_to_msg, qos_profile, to_time, topic_class
from tests.conftest import consumer_peers, spin_until

T_NS = 1_000_000
CYCLES = 30
SENSORS = tuple(t.name for t in contract.SENSOR_TOPICS)


def _setpoint(k: int) -> PvaSegment:
    v = np.array([0.35, -0.1, 0.0])
    return PvaSegment(k * T_NS, 1e-3, Pva(v * k * 1e-3, v, np.zeros(3)), Pva(v * (k + 1) * 1e-3, v, np.zeros(3)))


def _reading(k: int) -> dict[str, np.ndarray]:
    """Sensor values that name their cycle k, per field of SensorFrame."""
    return {"scale_position_m": np.array([1.0, 2.0, 3.0]) * k * 1e-6,
            "scale_velocity_m_s": np.array([-1.0, -2.0, 3.0]) * k,
            "specific_force_m_s2": np.array([0.1 * k, -0.1 * k, 9.81 + 1e-3 * k]),
            "drive_current_a": np.array([k + 0.1, k + 0.2, k + 0.3])}


def _sensor_msgs(k: int) -> dict[str, object]:
    stamp, r = to_time(k * T_NS), _reading(k)
    scale = JointState(name=list(contract.AXES), position=r["scale_position_m"].tolist(),
                       velocity=r["scale_velocity_m_s"].tolist())
    scale.header.stamp = stamp
    imu = Imu()
    imu.header.stamp = stamp
    imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = r["specific_force_m_s2"].tolist()
    current = JointState(name=list(contract.AXES), effort=r["drive_current_a"].tolist())
    current.header.stamp = stamp
    return {contract.LINEAR_SCALE.name: scale, contract.ACCELEROMETER.name: imu, contract.DRIVE_CURRENT.name: current}


class RecordingStrategy:
    """A test strategy: records what the node hands it; the axes get the setpoint, the scanner holds the scale
    position (so the published commands show which sensor message was paired with which setpoint)."""

    name = "recording"
    status = "ok"

    def __init__(self) -> None:
        self.calls: list[tuple[PvaSegment, SensorFrame]] = []

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        self.calls.append((setpoint, sensors))
        return setpoint, PvaSegment.hold(setpoint.t0_ns, setpoint.duration_s, sensors.scale_position_m)

    def take_events(self) -> list[FaultEvent]:
        return []

    def health(self) -> dict[str, float]:
        return {}


def _arrival_order(rng: np.random.Generator) -> list[tuple[str, int]]:
    """(topic, cycle) in a shuffled order that keeps each topic's stamps in sequence: the sensors of cycle k in
    a random order within [k, k+1), the setpoint of k anywhere in [k − 0.6, k + 0.4), i.e. sometimes first,
    sometimes after some sensors of k, sometimes before the last sensors of k − 1 (running ahead)."""
    keyed = [(k + rng.uniform(), name, k) for k in range(CYCLES) for name in SENSORS]
    keyed += [(k - 0.6 + rng.uniform(), contract.SETPOINT.name, k) for k in range(CYCLES)]
    return [(name, k) for _, name, k in sorted(keyed)]


@pytest.fixture
def recording_strategy(monkeypatch: pytest.MonkeyPatch) -> RecordingStrategy:
    """RecordingStrategy registered in the strategy table (as a new strategy would be) for this test only."""
    strategy = RecordingStrategy()
    monkeypatch.setitem(registry.STRATEGIES, "recording", lambda settings, config, start_m: strategy)
    monkeypatch.setattr(compensator_node, "STRATEGY_NAMES", (*registry.STRATEGY_NAMES, "recording"))
    return strategy


def test_setpoint_and_sensors_are_paired_by_stamp_whatever_the_arrival_order(
        ros_context: object, recording_strategy: RecordingStrategy, monkeypatch: pytest.MonkeyPatch) -> None:
    node = CompensatorNode(context=ros_context, parameter_overrides=[Parameter("strategy", value="recording")])
    arrived: list[tuple[str, int]] = []
    on_input = node._on_input

    def log_arrival(name: str, data: bytes) -> None:  # the node's own input callback (serialized messages)
        arrived.append((name, stamp_of(data) // T_NS))
        on_input(name, data)

    monkeypatch.setattr(node, "_on_input", log_arrival)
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

    order = _arrival_order(np.random.default_rng(18))
    for i, (name, k) in enumerate(order):  # one message at a time: it arrives before the next is sent
        msg = pva_to_msg(_setpoint(k), contract.AXES) if name == contract.SETPOINT.name else _sensor_msgs(k)[name]
        pubs[name].publish(msg)
        spin_until(executor, lambda i=i: len(arrived) == i + 1)
    spin_until(executor, lambda: all(len(v) == CYCLES for v in got.values()))
    assert arrived == order and not node.stopped.done()
    per_cycle = [[name for name, j in order if j == k] for k in range(CYCLES)]
    setpoint_first = [names[0] == contract.SETPOINT.name for names in per_cycle]
    assert any(setpoint_first) and not all(setpoint_first)
    assert len({tuple(n for n in names if n != contract.SETPOINT.name) for names in per_cycle}) > 3
    assert any(k > j for (name, k), (_, j) in itertools.pairwise(order) if name == contract.SETPOINT.name)  # ahead

    assert len(recording_strategy.calls) == CYCLES
    for k, (setpoint, frame) in enumerate(recording_strategy.calls):
        assert setpoint.t0_ns == frame.stamp_ns == k * T_NS
        np.testing.assert_array_equal(setpoint.end.p, _setpoint(k).end.p)
        for field, value in _reading(k).items():
            np.testing.assert_array_equal(getattr(frame, field), value, err_msg=f"cycle {k}: {field}")
        machine, scanner = got[contract.MACHINE_COMMAND.name][k], got[contract.SCANNER_COMMAND.name][k]
        assert machine.t0_ns == scanner.t0_ns == k * T_NS
        np.testing.assert_array_equal(machine.end.p, setpoint.end.p)
        np.testing.assert_array_equal(scanner.end.p, frame.scale_position_m)
    node.destroy_node()
    peer.destroy_node()


def test_compensator_never_subscribes_to_tcp_true(ros_context: object) -> None:
    node = CompensatorNode(context=ros_context)
    topics = {s.topic_name for s in node.subscriptions}
    assert contract.TCP_TRUE.name not in topics
    assert {contract.SETPOINT.name, *(t.name for t in contract.SENSOR_TOPICS)} <= topics
    node.destroy_node()
