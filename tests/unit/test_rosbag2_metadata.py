"""A bag carries what rosbag2 (Jazzy, rosbag2_storage_mcap) writes into MCAP, so `ros2 bag info` reads it:
channel metadata `offered_qos_profiles` and `topic_type_hash`, and `rosbag2` metadata records whose
`serialized_metadata` is a version-9 BagMetadata (checked with rosbags' own rosbag2 metadata reader)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from hybridpos import contract as c
from hybridpos import rosbag2meta
from hybridpos.bagio import open_bag
from hybridpos.bagwriter import BagWriter
from tests.unit import bag_synth

CYCLES = 25


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[tuple[str, bytes]]]:
    messages = bag_synth.cycles(CYCLES)
    path = tmp_path_factory.mktemp("rosbag2") / "run.mcap"
    with BagWriter(path, metadata={"strategy": "none"}) as writer:
        for topic, data in messages:
            writer.write(topic, data, 0)
    return path, messages


def records(path: Path) -> list[dict]:
    with open(path, "rb") as f:
        return [yaml.safe_load(m.metadata[rosbag2meta.SERIALIZED_KEY]) for m in make_reader(f).iter_metadata()
                if m.name == rosbag2meta.METADATA_RECORD]


def test_every_channel_has_rosbag2s_qos_and_type_hash(bag: tuple[Path, list]) -> None:
    with open(bag[0], "rb") as f:
        channels = make_reader(f).get_summary().channels.values()
    for channel in channels:
        topic = c.TOPICS_BY_NAME[channel.topic]
        assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert channel.metadata["topic_type_hash"] == rosbag2meta.type_hash(topic.type_name)
        (qos,) = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert qos["depth"] == topic.qos.depth and qos["history"] == "keep_last"
        assert qos["durability"] == ("transient_local" if topic.qos.transient_local else "volatile")


def test_the_last_rosbag2_record_counts_every_message_and_the_first_none(bag: tuple[Path, list]) -> None:
    path, messages = bag
    first, last = records(path)[0], records(path)[-1]
    assert (first["version"], first["message_count"], first["starting_time"]["nanoseconds_since_epoch"]) == (
        9, 0, rosbag2meta.NEVER_NS)
    info = open_bag(path)
    stamps = [int(s) for t in info.topics.values() for s in t.stamps_ns]
    assert last["version"] == 9 and last["storage_identifier"] == "mcap" and last["ros_distro"] == "jazzy"
    assert last["message_count"] == len(messages) == last["files"][0]["message_count"]
    assert last["starting_time"]["nanoseconds_since_epoch"] == min(stamps) == 0
    assert last["duration"]["nanoseconds"] == max(stamps) == (CYCLES - 1) * bag_synth.PERIOD_NS
    assert last["relative_file_paths"] == ["run.mcap"] and last["custom_data"]["strategy"] == "none"
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in last["topics_with_message_count"]}
    assert counts == {name: t.count for name, t in info.topics.items()}
    for entry in last["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        assert meta["type_description_hash"] == rosbag2meta.type_hash(meta["type"])
        assert meta["offered_qos_profiles"][0]["reliability"] == "reliable"
    assert info.rosbag2() == last and info.chunk_compression == ("zstd",)


def test_rosbags_accepts_the_serialized_metadata_as_a_bag_directorys(bag: tuple[Path, list],
                                                                     tmp_path: Path) -> None:
    """rosbags' DirectoryReader parses metadata.yaml as rosbag2 does (version, storage, topics, QoS, hashes)."""
    path, messages = bag
    directory = tmp_path / "run"
    directory.mkdir()
    (directory / "run.mcap").write_bytes(path.read_bytes())
    (directory / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": records(path)[-1]}))
    with Reader(directory) as reader:
        assert reader.message_count == len(messages) and reader.ros_distro == "jazzy"
        assert reader.duration == (CYCLES - 1) * bag_synth.PERIOD_NS + 1  # rosbags counts the end inclusively
        tf = reader.topics[c.TF.name]
        assert tf.msgtype == c.TF.type_name and tf.msgcount == len([m for m in messages if m[0] == c.TF.name])
        digests = {conn.topic: conn.digest for conn in reader.connections}
        assert digests[c.TF.name] == rosbag2meta.type_hash(c.TF.type_name)
        assert sum(1 for _ in reader.messages()) == len(messages)


@pytest.mark.parametrize("type_name", sorted({t.type_name for t in c.TOPICS}))
def test_type_hashes_are_rosidls(type_name: str) -> None:
    """Each contract type's RIHS01 hash as rosidl_generator_type_description wrote it into the installed
    type description (share/<pkg>/msg/<Type>.json, what rmw reports), tf2_msgs' from ros2_ws/interfaces."""
    import json
    import sys

    package, _, name = type_name.split("/")
    description = Path(sys.prefix) / "share" / package / "msg" / f"{name}.json"
    hashes = {h["type_name"]: h["hash_string"] for h in json.loads(description.read_text())["type_hashes"]}
    assert rosbag2meta.type_hash(type_name) == hashes[type_name]
