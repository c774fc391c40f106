"""MCAP writer for the contract topics (DESIGN §8), ROS-free: raw CDR bytes in, a bag out.

Layout of a hybridpos bag (readable by Foxglove, `mcap` + mcap-ros2-support, rosbags >= 0.11, `ros2 bag`):
- header profile `ros2`; one schema per message type (encoding `ros2msg`, text from rosbags' Jazzy
  typestore), one channel per topic (encoding `cdr`; rosbag2's channel metadata `offered_qos_profiles` and
  `topic_type_hash`, hybridpos.rosbag2meta);
- messages in zstd-compressed chunks; log_time = the message's stamp (sim time, integer ns: the topic's
  `stamp_offset`; 0 for a latched contract topic without one; the latest stamp so far for a topic outside
  the contract, LATEST_STAMP), publish_time = the wall time at which the recorder received it;
- attachments (`program`, `config`, others by name) and metadata records `hybridpos` (contract version,
  strategy, parameters, all as strings) and `rosbag2` (the bag's rosbag2 metadata), written at the start
  so that a cut bag keeps them; `rosbag2` again with the counts when the bag closes, as rosbag2 does.
"""

from __future__ import annotations

import contextlib
import mimetypes
import struct
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, Self

from mcap.writer import CompressionType, Writer

from hybridpos import __version__, rosbag2meta
from hybridpos.contract import CONTRACT_VERSION, TOPICS, Topic, join_stamp

PROFILE = "ros2"
METADATA_NAME = "hybridpos"
CONTRACT_VERSION_KEY = "contract_version"
PROGRAM_NAME_KEY = "program_name"
CONTROL_PERIOD_KEY = "control_period_ns"
END_STAMP_KEY = "end_stamp_ns"  # the run's last stamp as planned (program end + settle time)
NAMESPACE_KEY = "namespace"  # the machine's ROS namespace ("/m1"): its topics are recorded as /m1/...
PROGRAM_ATTACHMENT = "program"
CONFIG_ATTACHMENT = "config"
DEFAULT_CHUNK_SIZE = 512 * 1024

_CDR_LE = b"\x00\x01"  # encapsulation kind CDR_LE (what rmw serializes), first 2 of the 4 header bytes
LATEST_STAMP = -1  # stamp_offset of a topic outside the contract: logged at the latest sim-time stamp so far


def message_stamp_ns(data: bytes | memoryview, offset: int = 4) -> int:
    """Sim-time stamp of a serialized message, in ns: the builtin_interfaces/Time (int32 sec, uint32 nanosec)
    at byte `offset` (4: right after the CDR encapsulation header, where every stamped contract message
    has its header stamp, or the clock for rosgraph_msgs/Clock). Raises ValueError for a non-little-endian,
    too short or negative-time message.
    """
    if len(data) < offset + 8 or bytes(data[:2]) != _CDR_LE:
        raise ValueError(f"not a little-endian CDR message with a stamp at byte {offset}: {bytes(data[:16])!r}")
    sec, nanosec = struct.unpack_from("<iI", data, offset)
    if sec < 0:
        raise ValueError(f"negative stamp sec={sec}")
    return join_stamp(sec, nanosec)


def header_stamp_ns(data: bytes | memoryview) -> int:
    """The stamp of a contract message whose header leads (message_stamp_ns at offset 4)."""
    return message_stamp_ns(data, 4)


def media_type(file_name: str) -> str:
    """The media type an attached file is recorded with (from its name; text/plain when unknown)."""
    return mimetypes.guess_type(file_name)[0] or "text/plain"


def message_definitions(type_names: Iterable[str]) -> dict[str, str]:
    """`ros2msg` schema text (the type's .msg followed by its dependencies) for each type name."""
    store = rosbag2meta.typestore()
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
        self._file_name = Path(getattr(self._stream, "name", "") or "bag.mcap").name
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, Topic] = {}
        self._channels: dict[str, int] = {}
        self._offsets: dict[str, int | None] = {}
        self._sequence: dict[str, int] = {}
        self._span: tuple[int, int] | None = None  # first and last log time written
        self._custom: dict[str, str] = {}
        self._closed = False
        for topic in topics:
            self.add_topic(topic)
        self.add_metadata({CONTRACT_VERSION_KEY: str(CONTRACT_VERSION), **(metadata or {})})
        for name, data in (attachments or {}).items():
            self.attach(name, data)

    def add_topic(self, topic: Topic) -> None:
        """Register a channel for `topic` (its schema too, once per type); its messages' stamps are read at
        `topic.stamp_offset` (LATEST_STAMP for a topic outside the contract)."""
        if topic.name in self._channels:
            return
        if topic.type_name not in self._schemas:
            text = message_definitions([topic.type_name])[topic.type_name]
            self._schemas[topic.type_name] = self._writer.register_schema(topic.type_name, "ros2msg", text.encode())
        self._topics[topic.name] = topic
        self._channels[topic.name] = self._writer.register_channel(
            topic.name, "cdr", self._schemas[topic.type_name],
            {rosbag2meta.QOS_KEY: rosbag2meta.offered_qos_yaml(topic.qos),
             rosbag2meta.TYPE_HASH_KEY: rosbag2meta.type_hash(topic.type_name)})
        self._offsets[topic.name] = topic.stamp_offset
        self._sequence[topic.name] = 0

    def write(self, topic: str, data: bytes, receive_time_ns: int) -> int:
        """Append one serialized message of `topic` as received; returns its stamp (the log_time), ns."""
        offset = self._offsets[topic]
        if offset is None:  # a latched contract topic: it describes the run from its start
            stamp = 0
        elif offset == LATEST_STAMP:
            stamp = self._span[1] if self._span else 0
        else:
            stamp = message_stamp_ns(data, offset)
        seq = self._sequence[topic] = self._sequence[topic] + 1
        self._writer.add_message(self._channels[topic], stamp, data, receive_time_ns, seq)
        self._span = (stamp, stamp) if self._span is None else (min(self._span[0], stamp), max(self._span[1], stamp))
        return stamp

    def attach(self, name: str, data: bytes | str, media_type: str = "text/plain") -> None:
        """Attach a file's content under `name` (e.g. PROGRAM_ATTACHMENT, CONFIG_ATTACHMENT)."""
        now = time.time_ns()
        raw = data.encode() if isinstance(data, str) else data
        self._writer.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type, data=raw)
        self._stream.flush()

    def add_metadata(self, values: Mapping[str, str]) -> None:
        """Write a `hybridpos` metadata record (readers merge them in file order) and the rosbag2 record with
        them as its custom_data."""
        values = {str(k): str(v) for k, v in values.items()}
        self._custom.update(values)
        self._writer.add_metadata(METADATA_NAME, values)
        self._write_rosbag2()
        self._stream.flush()

    def _write_rosbag2(self) -> None:
        topics = [rosbag2meta.TopicCount(t.name, t.type_name, t.qos, self._sequence[t.name])
                  for t in self._topics.values()]
        start, end = self._span or (None, None)
        text = rosbag2meta.serialized_metadata(self._file_name, topics, start, end, self._custom)
        self._writer.add_metadata(rosbag2meta.METADATA_RECORD, {rosbag2meta.SERIALIZED_KEY: text})

    def close(self) -> None:
        """Finish the MCAP (the final rosbag2 record, last chunk, summary, footer) and close the file if it was
        opened here."""
        if self._closed:
            return
        self._closed = True
        self._write_rosbag2()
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
