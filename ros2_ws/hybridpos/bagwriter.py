"""MCAP writer for the contract topics (DESIGN §8), ROS-free: raw CDR bytes in, a bag out.

Layout of a hybridpos bag (readable by Foxglove, `mcap` + mcap-ros2-support, rosbags >= 0.11):
- header profile `ros2`; one schema per message type (encoding `ros2msg`, text from rosbags' Jazzy
  typestore), one channel per contract topic (encoding `cdr`, rosbag2's `offered_qos_profiles` metadata);
- messages in zstd-compressed chunks; log_time = the message's header stamp (sim time, integer ns),
  publish_time = the wall time at which the recorder received it;
- attachments (`program`, `config`, others by name) and one metadata record `hybridpos` (contract version,
  strategy, parameters, all as strings), written at the start so that a cut bag keeps them.
"""

from __future__ import annotations

import contextlib
import struct
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, Self

from mcap.writer import CompressionType, Writer

from hybridpos import __version__
from hybridpos.contract import CONTRACT_VERSION, TOPICS, QosSpec, Topic, join_stamp

PROFILE = "ros2"
METADATA_NAME = "hybridpos"
CONTRACT_VERSION_KEY = "contract_version"
PROGRAM_NAME_KEY = "program_name"
CONTROL_PERIOD_KEY = "control_period_ns"
PROGRAM_ATTACHMENT = "program"
CONFIG_ATTACHMENT = "config"
DEFAULT_CHUNK_SIZE = 512 * 1024

_CDR_LE = b"\x00\x01"  # encapsulation kind CDR_LE (what rmw serializes), first 2 of the 4 header bytes
_INFINITE = "{sec: 9223372036, nsec: 854775807}"


def header_stamp_ns(data: bytes | memoryview) -> int:
    """Sim-time stamp of a serialized contract message, in ns.

    Every contract message starts with a builtin_interfaces/Time (its header stamp, or the clock for
    rosgraph_msgs/Clock) right after the 4-byte CDR encapsulation header: int32 sec, uint32 nanosec.
    Raises ValueError for a non-little-endian, too short or negative-time message.
    """
    if len(data) < 12 or bytes(data[:2]) != _CDR_LE:
        raise ValueError(f"not a little-endian CDR message with a leading stamp: {bytes(data[:12])!r}")
    sec, nanosec = struct.unpack_from("<iI", data, 4)
    if sec < 0:
        raise ValueError(f"negative stamp sec={sec}")
    return join_stamp(sec, nanosec)


def offered_qos_yaml(spec: QosSpec) -> str:
    """rosbag2's `offered_qos_profiles` channel metadata (a YAML list of one profile) for `spec`."""
    return (
        "- history: keep_last\n"
        f"  depth: {spec.depth}\n"
        f"  reliability: {'reliable' if spec.reliable else 'best_effort'}\n"
        f"  durability: {'transient_local' if spec.transient_local else 'volatile'}\n"
        f"  deadline: {_INFINITE}\n"
        f"  lifespan: {_INFINITE}\n"
        "  liveliness: automatic\n"
        f"  liveliness_lease_duration: {_INFINITE}\n"
        "  avoid_ros_namespace_conventions: false\n"
    )


def message_definitions(type_names: Iterable[str]) -> dict[str, str]:
    """`ros2msg` schema text (the type's .msg followed by its dependencies) for each type name."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    return {name: store.generate_msgdef(name, ros_version=2)[0] for name in sorted(set(type_names))}


class BagWriter:
    """Writes one MCAP bag of contract topics; use as a context manager (the exit finishes the file).

    `output` is a path (opened and closed here) or a binary stream (left open, as mcap's Writer does).
    """

    def __init__(
        self,
        output: str | Path | IO[bytes],
        *,
        topics: Iterable[Topic] = TOPICS,
        metadata: Mapping[str, str] | None = None,
        attachments: Mapping[str, bytes | str] | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
    ) -> None:
        self._owns_stream = isinstance(output, (str, Path))
        # closed by close(): the bag stays open across the recorder's callbacks
        self._stream: IO[bytes] = open(output, "wb") if isinstance(output, (str, Path)) else output  # noqa: SIM115
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library=f"hybridpos/{__version__}")
        topics = tuple(topics)
        schema_text = message_definitions(t.type_name for t in topics)
        schema_ids = {
            name: self._writer.register_schema(name, "ros2msg", text.encode())
            for name, text in schema_text.items()
        }
        self._channels: dict[str, int] = {
            t.name: self._writer.register_channel(
                t.name, "cdr", schema_ids[t.type_name], {"offered_qos_profiles": offered_qos_yaml(t.qos)}
            )
            for t in topics
        }
        self._sequence = dict.fromkeys(self._channels, 0)
        self._closed = False
        self.add_metadata({CONTRACT_VERSION_KEY: str(CONTRACT_VERSION), **(metadata or {})})
        for name, data in (attachments or {}).items():
            self.attach(name, data)

    def write(self, topic: str, data: bytes, receive_time_ns: int) -> int:
        """Append one serialized message of `topic` as received; returns its stamp (the log_time), ns."""
        stamp = header_stamp_ns(data)
        seq = self._sequence[topic] = self._sequence[topic] + 1
        self._writer.add_message(self._channels[topic], stamp, data, receive_time_ns, seq)
        return stamp

    def attach(self, name: str, data: bytes | str, media_type: str = "text/plain") -> None:
        """Attach a file's content under `name` (e.g. PROGRAM_ATTACHMENT, CONFIG_ATTACHMENT)."""
        now = time.time_ns()
        raw = data.encode() if isinstance(data, str) else data
        self._writer.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type, data=raw)
        self._stream.flush()

    def add_metadata(self, values: Mapping[str, str]) -> None:
        """Write a `hybridpos` metadata record; readers merge the records in file order."""
        self._writer.add_metadata(METADATA_NAME, {str(k): str(v) for k, v in values.items()})
        self._stream.flush()

    def close(self) -> None:
        """Finish the MCAP (last chunk, summary, footer) and close the file if it was opened here."""
        if self._closed:
            return
        self._closed = True
        self._writer.finish()
        self._stream.flush()
        if self._owns_stream:
            self._stream.close()

    def abandon(self) -> None:
        """Close the file without finishing the MCAP, after a write error: nothing more is written on top of a
        record that may be incomplete, so readers recover the bag up to its last complete chunk (as `cut`)."""
        self._closed = True
        if self._owns_stream:
            with contextlib.suppress(OSError):  # flushing the buffer fails again on a full disk
                self._stream.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
