"""A live parameter set mid-run from an rclpy client: applied from the next cycle, recorded in the bag,
reproduced by the batch engine (the same core, the same cycle) and by replay; a refused value changes nothing."""

from __future__ import annotations

import dataclasses
import threading
from pathlib import Path

import numpy as np
import pytest

from compensator_node.strategy import PARAMETERS_STATUS, StrategySettings
from hybridpos import contract, engine
from hybridpos.bagio import load_recording
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.launcher import DomainLease
from hybridpos.replay import replay
from hybridpos.rosengine import run_ros
from tests.graph.test_replay import COMMANDS, assert_bit_identical, commands

PROGRAM = PROGRAM_DIR / "corner_r5.ngc"
SETTINGS = StrategySettings("frequency_split")
SET_AT_S = 0.3  # sim time at which the client sets the parameters (the corner runs ~1.4 s)
# 600 Hz: beyond the descriptor's range, refused in the settings' words (not rclpy's); the Kalman tuning is taken
# (and recorded) by the split too, which does not use it
REFUSED = {"cutoff_frequency_hz": 600.0}
ACCEPTED = {"cutoff_frequency_hz": 6, "filter_order": 2, "kalman_acc_input_std_m_s2": 1e-3}


@pytest.fixture(scope="module")
def live_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[object]]:
    """A graph run of the corner; at SET_AT_S a client sets REFUSED, then ACCEPTED: (bag, the two results)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from rosgraph_msgs.msg import Clock

    from hybridpos.rosio import from_time

    bag = tmp_path_factory.mktemp("live") / "live.mcap"
    lease = DomainLease()
    failure: list[BaseException] = []

    def target() -> None:
        try:
            run_ros(PROGRAM, SETTINGS, load_config(), bag_path=bag, domain_id=lease.domain_id)
        except BaseException as exc:  # reported by the test
            failure.append(exc)

    thread = threading.Thread(target=target)
    context = Context()
    rclpy.init(context=context, domain_id=lease.domain_id)
    results: list[object] = []
    try:
        node = Node("live_parameter_client", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        clock_ns = [0]
        node.create_subscription(Clock, contract.CLOCK.name, lambda m: clock_ns.__setitem__(0, from_time(m.clock)), 10)
        client = AsyncParameterClient(node, contract.COMPENSATOR)
        thread.start()
        for values in (REFUSED, ACCEPTED):
            future = None
            while thread.is_alive() and (future is None or not future.done()):
                if future is None and clock_ns[0] >= contract.seconds_to_ns(SET_AT_S) and client.services_are_ready():
                    future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
                executor.spin_once(timeout_sec=0.01)
            assert future is not None and future.done(), f"the run ended before the set ({failure})"
            results.append(future.result().results[0])
        thread.join(timeout=120)
    finally:
        rclpy.try_shutdown(context=context)
        lease.release()
    assert not failure, failure
    return bag, results


def _changes(bag: Path) -> list[tuple[int, dict[str, str]]]:
    name = f"{contract.COMPENSATOR}: {PARAMETERS_STATUS}"
    return [(d.stamp_ns, d.values) for d in load_recording(bag).diagnostics if d.name == name]


def test_a_refused_value_is_answered_and_changes_nothing(live_run: tuple[Path, list[object]]) -> None:
    refused, accepted = live_run[1]
    assert not refused.successful and "'cutoff_frequency_hz' = 600 is out of range [0.01, 500) Hz" in refused.reason
    assert accepted.successful
    assert len(_changes(live_run[0])) == 1  # only the accepted set is recorded


def test_the_accepted_set_acts_from_one_cycle_on_as_the_batch_engine_says(live_run: tuple[Path, list[object]]) -> None:
    bag = live_run[0]
    ((stamp_ns, values),) = _changes(bag)
    assert values["cutoff_frequency_hz"] == "6.0" and values["filter_order"] == "2"
    assert values["kalman_acc_input_std_m_s2"] == "0.001"
    config = load_config()
    k = contract.cycle_of(stamp_ns, config.timing.control_period_ns)
    assert k >= round(SET_AT_S / config.timing.control_period_s)
    ros = load_recording(bag).machine_command
    unchanged = engine.run(PROGRAM, SETTINGS, config).recording.machine_command
    changed = dataclasses.replace(SETTINGS, cutoff_frequency_hz=6.0, filter_order=2, kalman_acc_input_std_m_s2=1e-3)
    batch = engine.run(PROGRAM, SETTINGS, config, changes={k: changed}).recording.machine_command
    np.testing.assert_array_equal(ros.p1, batch.p1)  # the same cycle, the same core
    assert np.array_equal(ros.p1[:k], unchanged.p1[:k])  # before it: the run as started
    assert not np.array_equal(ros.p1[k], unchanged.p1[k])  # from it on: the new filter


def test_replay_sets_the_recorded_parameters_at_the_same_cycle(live_run: tuple[Path, list[object]],
                                                               tmp_path: Path) -> None:
    bag = live_run[0]
    result = replay(bag, contract.COMPENSATOR, out_path=tmp_path / "replayed.mcap")
    for topic, joints in COMMANDS:
        assert_bit_identical(commands(bag, topic, joints),
                             commands(result.out_path, topic, joints, contract.replay_name(topic)))
