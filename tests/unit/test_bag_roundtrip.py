"""A bag written by BagWriter reads back with mcap + mcap_ros2, with rosbags, and with our own decoder."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from hybridpos import contract as c
from hybridpos.bagio import load_recording, open_bag
from hybridpos.bagwriter import BagWriter, header_stamp_ns
from tests.unit import bag_synth

CYCLES = 50
PROGRAM = "G1 X0.01 F1200\n"
CONFIG = "timing:\n  control_period_s: 0.001\n"


def write(output, messages) -> None:  # type: ignore[no-untyped-def]
    with BagWriter(output, metadata={"strategy": "none", "gain": "0.5"},
                   attachments={"program": PROGRAM, "config": CONFIG}) as bag:
        for i, (topic, data) in enumerate(messages):
            bag.write(topic, data, 1_000_000_000 + i)


@pytest.fixture(scope="module")
def messages() -> list[tuple[str, bytes]]:
    return bag_synth.cycles(CYCLES)


@pytest.fixture(scope="module")
def bag_file(messages: list[tuple[str, bytes]], tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("bag") / "run.mcap"
    write(path, messages)
    return path


def test_mcap_reader_decodes_every_message_with_its_stamp_as_log_time(messages) -> None:  # type: ignore[no-untyped-def]
    buf = io.BytesIO()
    write(buf, messages)
    buf.seek(0)
    reader = make_reader(buf, decoder_factories=[DecoderFactory()])
    header = reader.get_header()
    assert header.profile == "ros2"
    seen = []
    for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
        assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
        assert schema.name == c.TOPICS_BY_NAME[channel.topic].type_name
        assert message.log_time == stamp_of(channel.topic, decoded)
        seen.append((channel.topic, message.data, message.publish_time))
    assert [(t, d) for t, d, _ in seen] == messages  # raw bytes as written, in order
    assert [p for _, _, p in seen] == [1_000_000_000 + i for i in range(len(messages))]
    summary = reader.get_summary()
    assert summary is not None and summary.chunk_indexes
    assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
    attachments = {a.name: a.data for a in reader.iter_attachments()}
    assert attachments == {"program": PROGRAM.encode(), "config": CONFIG.encode()}
    records = list(reader.iter_metadata())
    assert [m.name for m in records] == ["hybridpos", "rosbag2", "rosbag2"]  # rosbag2's at the start and the end
    assert records[0].metadata == {"contract_version": str(c.CONTRACT_VERSION), "strategy": "none", "gain": "0.5"}


def stamp_of(topic: str, decoded: Any) -> int:
    """The sim time a message describes: its header stamp, the clock, the first transform's, 0 when latched."""
    if topic == c.CLOCK.name:
        stamp = decoded.clock
    elif topic in (c.TF.name, c.TF_STATIC.name):
        stamp = decoded.transforms[0].header.stamp
    elif topic == c.ROBOT_DESCRIPTION.name:
        return 0
    else:
        stamp = decoded.header.stamp
    return c.join_stamp(stamp.sec, stamp.nanosec)


def test_rosbags_reads_the_mcap_file_directly(bag_file: Path, messages) -> None:  # type: ignore[no-untyped-def]
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag_file) as reader:
        assert reader.message_count == len(messages)
        counts = {conn.topic: conn.msgcount for conn in reader.connections}
        assert counts[c.TCP_ACTUAL.name] == CYCLES and counts[c.PATH.name] == 1
        qos = {conn.topic: conn.ext.offered_qos_profiles[0] for conn in reader.connections}
        assert qos[c.PATH.name].durability.name == "TRANSIENT_LOCAL" and qos[c.PATH.name].depth == 1
        setpoint_qos = qos[c.SETPOINT.name]
        assert setpoint_qos.reliability.name == "RELIABLE" and setpoint_qos.depth == c.SETPOINT.qos.depth
        setpoints = [store.deserialize_cdr(raw, conn.msgtype) for conn, _t, raw in reader.messages()
                     if conn.topic == c.SETPOINT.name]
    assert len(setpoints) == CYCLES
    np.testing.assert_array_equal(setpoints[7].points[1].positions, bag_synth.pva(7, 1.0)[1, 0])


def test_own_decoder_matches_mcap_ros2_decoder(bag_file: Path) -> None:
    rec = load_recording(bag_file)
    ref: dict[str, list] = {}
    with open(bag_file, "rb") as f:
        for _s, channel, _m, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            ref.setdefault(channel.topic, []).append(msg)

    def pva(topic: c.Topic) -> np.ndarray:
        return np.array([[[getattr(p, f) for f in ("positions", "velocities", "accelerations")] for p in m.points]
                         for m in ref[topic.name]])

    for series, topic in ((rec.setpoint, c.SETPOINT), (rec.machine_command, c.MACHINE_COMMAND),
                          (rec.scanner_command, c.SCANNER_COMMAND)):
        want = pva(topic)
        start = np.stack([series.p0, series.v0, series.a0], 1)
        got = np.stack([start, np.stack([series.p1, series.v1, series.a1], 1)], 1)
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(rec.scale_position.values, [m.position for m in ref[c.LINEAR_SCALE.name]])
    np.testing.assert_array_equal(rec.scale_velocity.values, [m.velocity for m in ref[c.LINEAR_SCALE.name]])
    np.testing.assert_array_equal(rec.drive_current.values, [m.effort for m in ref[c.DRIVE_CURRENT.name]])
    acc = [[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
           for m in ref[c.ACCELEROMETER.name]]
    np.testing.assert_array_equal(rec.specific_force.values, acc)
    for series, topic in ((rec.scanner_state, c.SCANNER_STATE), (rec.tcp_error, c.TCP_ERROR)):
        np.testing.assert_array_equal(series.values, [[m.vector.x, m.vector.y, m.vector.z] for m in ref[topic.name]])
    for fine, topic in ((rec.tcp_true, c.TCP_TRUE), (rec.tcp_actual, c.TCP_ACTUAL)):
        rows = np.concatenate([np.frombuffer(bytes(m.data), "<f8").reshape(-1, 4) for m in ref[topic.name]])
        stamps = np.repeat([c.join_stamp(m.header.stamp.sec, m.header.stamp.nanosec) for m in ref[topic.name]],
                           [m.width for m in ref[topic.name]])
        np.testing.assert_array_equal(fine.points_m, rows[:, :3])
        np.testing.assert_array_equal(fine.times_ns, stamps + np.round(rows[:, 3] * 1e9).astype(np.int64))
    diag = [(s.hardware_id, s.level, s.name, s.message, {v.key: v.value for v in s.values})
            for m in ref[c.DIAGNOSTICS.name] for s in m.status]
    assert [(d.node, d.level, d.name, d.message, d.values) for d in rec.diagnostics] == diag
    path = [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in ref[c.PATH.name][0].poses]
    np.testing.assert_array_equal(rec.extra["path_m"], path)


def test_recording_has_stamps_on_the_grid_and_absolute_fine_times(bag_file: Path) -> None:
    rec = load_recording(bag_file)
    grid = np.arange(CYCLES, dtype=np.int64) * bag_synth.PERIOD_NS
    assert rec.control_period_ns == bag_synth.PERIOD_NS
    for series in (rec.setpoint, rec.scale_position, rec.tcp_error):
        np.testing.assert_array_equal(series.stamps_ns, grid)
    np.testing.assert_array_equal(rec.extra["clock_ns"], grid)
    # the last cycle's fine samples: t in (−T, 0] relative to its stamp, 10 per cycle, 0.1 ms apart
    np.testing.assert_array_equal(rec.tcp_true.times_ns[-10:], grid[-1] - np.arange(9, -1, -1) * 100_000)
    assert rec.tcp_true.times_ns.shape == (CYCLES * bag_synth.FINE,)
    np.testing.assert_allclose(rec.tcp_actual.points_m[-1], 0.5 + 49e-3 + 9 * np.array([1e-6, 2e-6, 3e-6]),
                               rtol=0, atol=1e-15)
    assert (rec.program_text, rec.config_yaml, rec.cut) == (PROGRAM, CONFIG, False)
    assert rec.metadata["strategy"] == "none"
    assert [s.values for s in rec.extra["status"]] == [{"laser_on": "false"}]


def test_open_bag_counts_and_stamp_ranges(bag_file: Path) -> None:
    info = open_bag(bag_file)
    assert set(info.topics) == {t.name for t in c.TOPICS}
    scale = info.topics[c.LINEAR_SCALE.name]
    assert (scale.count, scale.type_name) == (CYCLES, c.LINEAR_SCALE.type_name)
    assert (int(scale.stamps_ns.min()), int(scale.stamps_ns.max())) == (0, (CYCLES - 1) * bag_synth.PERIOD_NS)
    assert info.topics[c.DIAGNOSTICS.name].count == 1
    assert not info.cut and info.control_period_ns() == bag_synth.PERIOD_NS


def test_writer_finishes_the_bag_when_the_block_raises(tmp_path: Path, messages) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "raised.mcap"
    with pytest.raises(RuntimeError), BagWriter(path) as bag:
        for topic, data in messages[:30]:
            bag.write(topic, data, 0)
        raise RuntimeError("node crashed")
    info = open_bag(path)
    assert not info.cut and sum(t.count for t in info.topics.values()) == 30


def test_header_stamp_is_read_after_the_encapsulation_header() -> None:
    _topic, clock = next(m for m in bag_synth.cycles(3) if m[0] == c.CLOCK.name)
    assert header_stamp_ns(clock) == 0
    big_endian = b"\x00\x00\x00\x00" + clock[4:]
    with pytest.raises(ValueError, match="little-endian"):
        header_stamp_ns(big_endian)
    with pytest.raises(ValueError):
        header_stamp_ns(clock[:8])
    stamped = bag_synth.serialize(bag_synth.vector(3_000_000_007, 1.0), c.TCP_ERROR.type_name)
    assert header_stamp_ns(stamped) == 3_000_000_007
