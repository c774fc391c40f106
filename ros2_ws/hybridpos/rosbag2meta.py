"""What rosbag2 (Jazzy, rosbag2_storage_mcap) writes into an MCAP file besides the messages (ROS-free).

- per channel, metadata `offered_qos_profiles` (YAML list of the publishers' QoS profiles) and
  `topic_type_hash` (the type's RIHS01 hash, REP 2011, as rmw reports it);
- a metadata record `rosbag2` with one key `serialized_metadata`: the bag's rosbag2_storage::BagMetadata
  as YAML, version 9 (rosbag2_storage/yaml.hpp). SequentialWriter writes it when the bag opens (no messages
  yet, starting_time = the largest time point) and again when it closes; MCAPStorage::read_metadata (what
  `ros2 bag info` calls) takes the last one and the counts, start and duration from the MCAP summary.
Compression is the storage's (zstd chunks), not rosbag2_compression's: compression_format and _mode are ""
as rosbag2 writes them for the MCAP storage.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

import yaml

from hybridpos.contract import QosSpec

METADATA_RECORD = "rosbag2"
SERIALIZED_KEY = "serialized_metadata"
QOS_KEY, TYPE_HASH_KEY = "offered_qos_profiles", "topic_type_hash"
VERSION = 9
ROS_DISTRO = "jazzy"
STORAGE_ID = "mcap"
NEVER_NS = 2**63 - 1  # std::chrono::nanoseconds::max(), the opening record's starting_time
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml's: ≈ 6x faster on a bag's metadata
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE


def qos_profile(spec: QosSpec) -> dict[str, object]:
    """One rclcpp QoS profile as rosbag2 version 9 encodes it (policy names, durations as sec/nsec)."""
    return {"history": "keep_last", "depth": spec.depth,
            "reliability": "reliable" if spec.reliable else "best_effort",
            "durability": "transient_local" if spec.transient_local else "volatile",
            "deadline": dict(_INFINITE), "lifespan": dict(_INFINITE), "liveliness": "automatic",
            "liveliness_lease_duration": dict(_INFINITE), "avoid_ros_namespace_conventions": False}


def offered_qos_yaml(spec: QosSpec) -> str:
    """The channel metadata `offered_qos_profiles`: a YAML list of one profile."""
    return yaml.dump([qos_profile(spec)], Dumper=_DUMPER, sort_keys=False)


@cache
def typestore() -> Any:
    """rosbags' Jazzy type store: message definitions and type hashes of the standard messages."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


@cache
def type_hash(type_name: str) -> str:
    """RIHS01_<sha256> of 'pkg/msg/Type' (rosbags' implementation of REP 2011; a unit test compares it with
    the installed type descriptions that rmw reports, for every contract type)."""
    return str(typestore().hash_rihs01(type_name))


@dataclass(frozen=True)
class TopicCount:
    name: str
    type_name: str
    qos: QosSpec
    count: int


def serialized_metadata(file_name: str, topics: list[TopicCount], start_ns: int | None, end_ns: int | None,
                        custom_data: Mapping[str, str]) -> str:
    """The `serialized_metadata` YAML of a bag file; start/end None: no message (the opening record)."""
    count = sum(t.count for t in topics)
    start = NEVER_NS if start_ns is None else start_ns
    duration = 0 if start_ns is None or end_ns is None else end_ns - start_ns
    info = {
        "version": VERSION, "storage_identifier": STORAGE_ID,
        "duration": {"nanoseconds": duration}, "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type_name, "serialization_format": "cdr",
                                "offered_qos_profiles": [qos_profile(t.qos)],
                                "type_description_hash": type_hash(t.type_name)},
             "message_count": t.count} for t in topics],
        "compression_format": "", "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": dict(custom_data), "ros_distro": ROS_DISTRO,
    }
    return yaml.dump(info, Dumper=_DUMPER, sort_keys=False)


def parse(serialized: str) -> dict[str, Any]:
    """The BagMetadata of a `serialized_metadata` text (yaml.YAMLError when it is not YAML)."""
    return yaml.load(serialized, Loader=_LOADER) or {}
