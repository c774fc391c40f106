"""A batch run written as a bag reads back as the same Recording, in every reader, as a ROS bag would."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from compensator_node.strategy import StrategySettings
from hybridpos import cli, contract, engine
from hybridpos.bagexport import fine_times_s, write_bag
from hybridpos.bagio import load_recording, open_bag, stamp_gaps
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.recording import FineSeries, PvaSeries, Recording, VectorSeries
from hybridpos.scoring import score_recording
from sim_node.plant import Plant

PROGRAM = PROGRAM_DIR / "corner_r5.ngc"


@pytest.fixture(scope="module")
def config():  # type: ignore[no-untyped-def]
    return load_config()


@pytest.fixture(scope="module")
def batch(config) -> Recording:  # type: ignore[no-untyped-def]
    return engine.run(PROGRAM, StrategySettings("frequency_split"), config).recording


@pytest.fixture(scope="module")
def bag(batch: Recording, config, tmp_path_factory: pytest.TempPathFactory) -> Path:  # type: ignore[no-untyped-def]
    path = tmp_path_factory.mktemp("batch") / "corner.mcap"
    write_bag(batch, path, program_file=PROGRAM, config=config)
    return path


def assert_series_equal(a: object, b: object) -> None:
    """Bit-identical arrays (views as int64 make −0.0 ≠ 0.0 and compare NaNs too)."""
    for name in a.__dataclass_fields__:  # type: ignore[attr-defined]
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert x.shape == y.shape and x.dtype == y.dtype, name
        np.testing.assert_array_equal(x.view(np.int64), y.view(np.int64), err_msg=name)


def test_fine_times_are_the_plants_own(config) -> None:  # type: ignore[no-untyped-def]
    np.testing.assert_array_equal(fine_times_s(config.timing), Plant(config).initial_output().tcp_time_s)


def test_batch_bag_loads_back_bit_identical_to_the_recording(batch: Recording, bag: Path) -> None:
    loaded = load_recording(bag)
    assert not loaded.cut
    for field, value in vars(batch).items():
        if isinstance(value, (PvaSeries, VectorSeries, FineSeries)):
            assert_series_equal(value, getattr(loaded, field))
    assert (loaded.config_yaml, loaded.program_name, loaded.program_text) == (
        batch.config_yaml, PROGRAM.name, PROGRAM.read_text())
    assert score_recording(loaded).to_dict() == score_recording(batch).to_dict()


def test_batch_bag_has_every_contract_topic_once_per_cycle_and_the_ros_metadata(batch: Recording, bag: Path,
                                                                               config) -> None:  # type: ignore[no-untyped-def]
    info = open_bag(bag)
    cycles = len(batch.setpoint.stamps_ns)
    assert set(info.topics) == {t.name for t in contract.TOPICS}
    for topic in contract.PER_CYCLE_TOPICS:
        assert info.topics[topic.name].count == cycles, topic.name
        assert stamp_gaps(info.topics[topic.name].stamps_ns, batch.control_period_ns) == []
    assert info.topics[contract.PATH.name].count == 1
    loaded = load_recording(bag)
    assert loaded.diagnostics == batch.diagnostics and batch.diagnostics[-1].name == "sim_node: run"
    status = loaded.extra["status"]
    assert [s.values["laser_on"] for s in status] == ["false", "true", "true", "true", "false"]
    assert status[-1].values["done"] == "true" and status[0].stamp_ns == 0
    assert set(info.metadata) >= {"contract_version", "engine", "strategy", "filter_order", "cutoff_frequency_hz",
                                  "program", "config_hash", "program_name", "end_stamp_ns", "outcome"}
    assert info.metadata["outcome"] == "completed"
    assert int(info.metadata["end_stamp_ns"]) == batch.setpoint.stamps_ns[-1]
    assert info.metadata["engine"] == "batch" and info.metadata["config_hash"] == config.config_hash()


def test_batch_bag_shows_the_machine_to_viewers_as_sim_node_does(batch: Recording, bag: Path) -> None:
    """robot_description and /tf_static once at 0, /tf and /joint_states at the view cycles; the URDF's links
    are the TF tree's frames, rooted at `machine`, and the joint states are the plant's carriage positions."""
    info = open_bag(bag)
    cycles = len(batch.setpoint.stamps_ns)
    views = [contract.stamp_ns(k, batch.control_period_ns) for k in range(cycles)
             if contract.is_view_cycle(k, cycles - 1)]
    for topic in (contract.TF, contract.JOINT_STATES):
        assert info.topics[topic.name].stamps_ns.tolist() == views, topic.name
    for topic in (contract.ROBOT_DESCRIPTION, contract.TF_STATIC):
        assert info.topics[topic.name].stamps_ns.tolist() == [0], topic.name
    store = get_typestore(Stores.ROS2_JAZZY)

    def decoded(topic: contract.Topic) -> list:
        return [store.deserialize_cdr(d, topic.type_name) for d in info.messages[topic.name].data]

    import xml.etree.ElementTree as ET

    urdf = ET.fromstring(decoded(contract.ROBOT_DESCRIPTION)[0].data)
    links = {link.get("name") for link in urdf.iter("link")}
    edges = {(tf.header.frame_id, tf.child_frame_id) for m in decoded(contract.TF) + decoded(contract.TF_STATIC)
             for tf in m.transforms}
    joints = {(j.find("parent").get("link"), j.find("child").get("link")) for j in urdf.iter("joint")}
    assert edges == joints and links == {contract.FRAME_ID} | {child for _, child in edges}
    static = {tf.child_frame_id for tf in decoded(contract.TF_STATIC)[0].transforms}
    assert static == {"head", "tcp"}  # the condensed ram: both sites on one body
    joint_states = decoded(contract.JOINT_STATES)
    k = views.index(next(t for t in views if t > 0.2 * views[-1]))  # a view while the machine moves
    scale = batch.scale_position.values[views[k] // batch.control_period_ns]
    np.testing.assert_allclose(joint_states[k].position, scale, rtol=0, atol=1e-7)  # the scale reads the carriage


def test_rosbags_decodes_every_message_of_a_batch_bag(bag: Path) -> None:
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        decoded = [(conn.topic, store.deserialize_cdr(raw, conn.msgtype)) for conn, _t, raw in reader.messages()]
    assert len(decoded) == sum(t.count for t in open_bag(bag).topics.values())
    scale = [m for topic, m in decoded if topic == contract.LINEAR_SCALE.name]
    assert list(scale[10].name) == list(contract.AXES) and len(scale[10].position) == 3


def test_a_recording_whose_fine_samples_are_off_the_physics_grid_is_refused(batch: Recording, config,
                                                                             tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    shifted = FineSeries(batch.tcp_true.times_ns + 1, batch.tcp_true.points_m)
    bad = Recording(**{**vars(batch), "tcp_true": shifted})
    with pytest.raises(ValueError, match="fine samples are not 10 per cycle"):
        write_bag(bad, tmp_path / "bad.mcap", program_file=PROGRAM, config=config)


def test_run_engine_batch_with_bag_writes_a_bag_that_score_reads(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    bag = tmp_path / "run.mcap"
    assert cli.main(["run", str(PROGRAM), "--strategy", "frequency_split", "--engine", "batch", "--bag",
                     str(bag), "--json"]) == 0
    out = capsys.readouterr().out
    assert f"bag: {bag}" in out
    from_run = json.loads(out[out.index("{"):])
    assert cli.main(["score", str(bag), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == from_run
    assert cli.main(["inspect", str(bag), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert not report["cut"] and all(not t.get("gaps") for t in report["topics"])
    last_ns = max(t["last_stamp_ns"] for t in report["topics"] if t["count"])
    assert (report["storage_id"], report["ros_distro"], report["compression"]) == ("mcap", "jazzy", ["zstd"])
    assert (report["start_ns"], report["end_ns"], report["duration_ns"]) == (0, last_ns, last_ns)
    assert report["message_count"] == sum(t.count for t in open_bag(bag).topics.values())
    assert cli.main(["inspect", str(bag)]) == 0
    text = capsys.readouterr().out
    assert f"Duration:          {last_ns / 1e9:.9f}s" in text and "Storage id:        mcap" in text
    clock = next(t for t in report["topics"] if t["topic"] == contract.CLOCK.name)
    assert (f"Topic information: Topic: /clock | Type: rosgraph_msgs/msg/Clock | Count: {clock['count']} | "
            "Serialization Format: cdr") in text
