"""scanner_node in-process: cycle k waits for the scanner command of cycle k − 1 (it lags one cycle), the TCP is
tcp_true plus that command's deflection, clamped to the field, and saturation goes to /diagnostics."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from hybridpos import contract
from hybridpos.bagexport import fine_times_s
from hybridpos.config import load_config
from hybridpos.pva import PvaSegment
from hybridpos.rosio import fine_to_msg, from_time, msg_to_fine, pva_to_msg, qos_profile, topic_class
from scanner_node.node import ScannerNode
from tests.conftest import consumer_peers, spin_until

T_NS = 1_000_000
CYCLES = 8
SATURATED = 5  # the command of this cycle asks for 30 mm in x, beyond the ±20 mm field


def _deflection(k: int) -> np.ndarray:
    return np.array([0.03 if k == SATURATED else 1e-4 * k, -2e-4 * k, 1e-5 * k])


def _tcp_true(k: int, t_rel_s: np.ndarray) -> np.ndarray:
    return np.column_stack([t_rel_s + k * 1e-3, np.full_like(t_rel_s, 0.5), np.zeros_like(t_rel_s)])


def test_the_tcp_of_cycle_k_is_tcp_true_plus_the_command_of_cycle_k_minus_1_within_the_field(
        ros_context: object) -> None:
    config = load_config()
    node = ScannerNode(context=ros_context)
    peer = Node("peer", context=ros_context)
    inputs = (contract.TCP_TRUE, contract.SETPOINT, contract.SCANNER_COMMAND)
    pubs = {t.name: peer.create_publisher(topic_class(t), t.name, qos_profile(t.qos)) for t in inputs}
    actual: dict[int, np.ndarray] = {}
    errors: dict[int, np.ndarray] = {}
    diagnostics: list[object] = []
    consumers = consumer_peers(ros_context, (contract.TCP_ACTUAL,),
                               lambda _, m: actual.setdefault(from_time(m.header.stamp) // T_NS, msg_to_fine(m)[1]))
    peer.create_subscription(topic_class(contract.TCP_ERROR), contract.TCP_ERROR.name,
                             lambda m: errors.setdefault(from_time(m.header.stamp) // T_NS,
                                                         np.array([m.vector.x, m.vector.y, m.vector.z])),
                             qos_profile(contract.TCP_ERROR.qos))
    peer.create_subscription(topic_class(contract.DIAGNOSTICS), contract.DIAGNOSTICS.name, diagnostics.append,
                             qos_profile(contract.DIAGNOSTICS.qos))
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (node, peer, *consumers):
        executor.add_node(n)
    spin_until(executor, lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()) and node.outputs_matched)

    t_rel = fine_times_s(config.timing)
    setpoint_m = np.array([0.001, 0.5, 0.0])
    for k in range(CYCLES):  # structure and path for every cycle, commands only for cycles 0 and 1
        pubs[contract.TCP_TRUE.name].publish(fine_to_msg(k * T_NS, t_rel, _tcp_true(k, t_rel)))
        pubs[contract.SETPOINT.name].publish(pva_to_msg(PvaSegment.hold(k * T_NS, 1e-3, setpoint_m), contract.AXES))
    for k in range(2):
        pubs[contract.SCANNER_COMMAND.name].publish(
            pva_to_msg(PvaSegment.hold(k * T_NS, 1e-3, _deflection(k)), contract.SCANNER_JOINTS))
    spin_until(executor, lambda: len(actual) == 3)
    assert node.k == 3  # cycle 3 waits for the command of cycle 2
    for k in range(2, CYCLES - 1):
        pubs[contract.SCANNER_COMMAND.name].publish(
            pva_to_msg(PvaSegment.hold(k * T_NS, 1e-3, _deflection(k)), contract.SCANNER_JOINTS))
    spin_until(executor, lambda: len(actual) == CYCLES and len(errors) == CYCLES and diagnostics)

    field = np.array(config.scanner.field_half_width_m)
    for k in range(CYCLES):
        deflection = np.zeros(3) if k == 0 else np.clip(_deflection(k - 1), -field, field)
        np.testing.assert_allclose(actual[k], _tcp_true(k, t_rel) + deflection, rtol=0, atol=1e-15)
        np.testing.assert_allclose(errors[k], actual[k][-1] - setpoint_m, rtol=0, atol=1e-15)
    assert actual[SATURATED + 1][-1, 0] - _tcp_true(SATURATED + 1, t_rel)[-1, 0] == pytest.approx(0.02, abs=1e-15)
    assert node.scanner.saturated_s == 1e-3 and node.scanner.saturation_onsets == 1
    (status,) = [s for m in diagnostics for s in m.status if s.name.endswith("saturation")]
    assert from_time(diagnostics[0].header.stamp) == (SATURATED + 1) * T_NS
    assert {v.key: v.value for v in status.values}["saturated_time_s"] == "0.001000"
    node.destroy_node()
    peer.destroy_node()
