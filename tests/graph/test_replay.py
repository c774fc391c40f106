"""Replay of compensator_node on a recorded ROS bag, and the batch engine's bag against the ROS engine's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from compensator_node.strategy import StrategySettings
from hybridpos import cdrread, contract, engine
from hybridpos.bagexport import write_bag
from hybridpos.bagio import load_recording, open_bag, stamp_gaps
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.replay import replay
from hybridpos.rosengine import run_ros

PROGRAM = PROGRAM_DIR / "corner_r5.ngc"
STRATEGY = "frequency_split"
COMMANDS = ((contract.MACHINE_COMMAND, contract.AXES), (contract.SCANNER_COMMAND, contract.SCANNER_JOINTS))
STORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope="module")
def config():  # type: ignore[no-untyped-def]
    return load_config()


@pytest.fixture(scope="module")
def ros_bag(tmp_path_factory: pytest.TempPathFactory, config) -> Path:  # type: ignore[no-untyped-def]
    bag = tmp_path_factory.mktemp("ros") / "corner.mcap"
    run_ros(PROGRAM, StrategySettings(STRATEGY), config, bag_path=bag)
    return bag


def commands(bag: Path, topic: contract.Topic, joints: tuple[str, ...], name: str | None = None) -> dict:
    return cdrread.joint_trajectory(open_bag(bag).messages[name or topic.name].data, joints)


def assert_bit_identical(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key, value in a.items():
        x, y = np.asarray(value), np.asarray(b[key])
        assert x.shape == y.shape, key
        np.testing.assert_array_equal(x.view(np.int64), y.view(np.int64), err_msg=key)


def test_replayed_compensator_reproduces_the_recorded_commands_bit_for_bit(ros_bag: Path, tmp_path: Path) -> None:
    result = replay(ros_bag, contract.COMPENSATOR, out_path=tmp_path / "same.mcap")
    cycles = open_bag(ros_bag).topics[contract.SETPOINT.name].count
    assert result.cycles == cycles
    assert result.replayed == {contract.replay_name(t): cycles for t, _ in COMMANDS}
    for topic, joints in COMMANDS:
        assert_bit_identical(commands(ros_bag, topic, joints),
                             commands(result.out_path, topic, joints, contract.replay_name(topic)))
        assert_bit_identical(commands(ros_bag, topic, joints), commands(result.out_path, topic, joints))


def test_replay_with_another_strategy_gives_a_different_valid_bag(ros_bag: Path, tmp_path: Path) -> None:
    result = replay(ros_bag, contract.COMPENSATOR, out_path=tmp_path / "none.mcap",
                    user_ros_args=["-p", "strategy:=none"])
    info = open_bag(result.out_path)
    assert not info.cut and info.metadata["replay_node"] == contract.COMPENSATOR
    period = load_recording(result.out_path).control_period_ns
    setpoint = commands(ros_bag, contract.SETPOINT, contract.AXES)
    axes = commands(result.out_path, contract.MACHINE_COMMAND, contract.AXES, "/replay/machine/command")
    scan = commands(result.out_path, contract.SCANNER_COMMAND, contract.SCANNER_JOINTS, "/replay/scanner/command")
    for replayed in (axes, scan):
        assert stamp_gaps(replayed["stamps_ns"], period) == []
        np.testing.assert_array_equal(replayed["stamps_ns"], setpoint["stamps_ns"])
    np.testing.assert_array_equal(axes["p1"], setpoint["p1"])  # strategy none: the axes get the path
    assert np.all(scan["p0"] == 0.0) and np.all(scan["p1"] == 0.0)
    recorded = commands(ros_bag, contract.SCANNER_COMMAND, contract.SCANNER_JOINTS)
    assert np.max(np.abs(recorded["p1"])) > 1e-3  # frequency_split used the scanner: the bags differ
    with Reader(result.out_path) as reader:
        n = sum(1 for conn, _t, raw in reader.messages() if STORE.deserialize_cdr(raw, conn.msgtype) is not None)
    assert n == sum(t.count for t in info.topics.values())


def canonical(data: bytes, type_name: str) -> bytes:
    """The message re-serialized by rosbags (zero padding: rmw leaves padding bytes unset)."""
    return STORE.serialize_cdr(STORE.deserialize_cdr(data, type_name), type_name)


def test_batch_bag_equals_the_ros_bag_of_the_same_run(ros_bag: Path, tmp_path: Path, config) -> None:  # type: ignore[no-untyped-def]
    batch_bag = tmp_path / "batch.mcap"
    write_bag(engine.run(PROGRAM, StrategySettings(STRATEGY), config).recording, batch_bag, program_file=PROGRAM,
              config=config)
    ros, batch = open_bag(ros_bag), open_bag(batch_bag)
    assert set(ros.topics) == set(batch.topics)
    assert {k: ros.metadata[k] for k in ros.metadata if k != "engine"} == {
        k: batch.metadata[k] for k in batch.metadata if k != "engine"}
    for name in ros.topics:
        if name == contract.DIAGNOSTICS.name:  # rate-limited on wall time by the nodes: not reproducible
            continue
        r, b = ros.messages[name], batch.messages[name]
        assert sorted(r.log_time_ns) == b.log_time_ns, name
        by_stamp = dict(zip(r.log_time_ns, r.data))
        for stamp, data in zip(b.log_time_ns, b.data):
            assert canonical(by_stamp[stamp], r.type_name) == data, (name, stamp)
    a, b = load_recording(ros_bag), load_recording(batch_bag)
    for field in ("setpoint", "machine_command", "scanner_command", "scale_position", "drive_current",
                  "specific_force", "tcp_true", "tcp_actual", "scanner_state", "tcp_error"):
        for part in vars(getattr(a, field)):
            np.testing.assert_array_equal(getattr(getattr(a, field), part), getattr(getattr(b, field), part))
    assert a.extra["status"] == b.extra["status"]
    np.testing.assert_array_equal(a.extra["path_m"], b.extra["path_m"])


def test_replayed_trajectory_with_a_clock_every_3_cycles_gives_every_setpoint_bit_for_bit(config,  # type: ignore[no-untyped-def]
                                                                                          tmp_path: Path) -> None:
    """trajectory_node's inputs are /clock, one every `clock_every_cycles`: it still answers every cycle, and the
    replay counts cycles, not clocks."""
    every = config.model_copy(update={"timing": config.timing.model_copy(update={"clock_every_cycles": 3})})
    bag = tmp_path / "clock3.mcap"
    write_bag(engine.run(PROGRAM, StrategySettings(STRATEGY), every).recording, bag, program_file=PROGRAM,
              config=every)
    info = open_bag(bag)
    cycles = info.topics[contract.SETPOINT.name].count
    assert info.topics[contract.CLOCK.name].count == (cycles + 2) // 3 + (1 if (cycles - 1) % 3 else 0)
    result = replay(bag, contract.TRAJECTORY, out_path=tmp_path / "replayed.mcap")
    assert result.cycles == cycles and result.replayed == {contract.replay_name(contract.SETPOINT): cycles}
    assert_bit_identical(commands(bag, contract.SETPOINT, contract.AXES),
                         commands(result.out_path, contract.SETPOINT, contract.AXES,
                                  contract.replay_name(contract.SETPOINT)))
