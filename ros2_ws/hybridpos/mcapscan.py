"""One pass over an MCAP file with `mcap`'s StreamReader, tolerant of a cut tail (ROS-free).

A recorder that was killed leaves no DataEnd, summary or footer, and its last record may be incomplete.
The stream reader yields the file's records in order (chunks as records, decompressed and CRC-checked here
with mcap's `breakup_chunk`); a record that runs past the end of the file stops the pass: everything before it
is recovered and the scan is marked `cut`. A record that cannot be read before the end of the file is
corruption (BagError). After DataEnd only the summary follows: its schema and channel records are used (a
bag with no message has its channels only there), and a cut in it loses nothing.
"""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Chunk, DataEnd, Header, McapRecord, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from hybridpos.errors import BagError

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER = 0x01
_UNREADABLE = (McapError, struct.error, UnicodeDecodeError)  # what the stream reader raises on bytes it cannot read


@dataclass
class RawChannel:
    """The messages of one topic in file order: log/publish times (ns) and serialized bodies."""

    topic: str
    type_name: str
    message_encoding: str
    schema_encoding: str
    schema_text: str
    log_time_ns: list[int] = field(default_factory=list)
    publish_time_ns: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)


@dataclass(frozen=True)
class RawAttachment:
    name: str
    media_type: str
    data: bytes


@dataclass
class Scan:
    """What one pass recovered. `cut` is True when the file ends before its data section does."""

    path: str
    profile: str = ""
    channels: dict[str, RawChannel] = field(default_factory=dict)
    attachments: dict[str, RawAttachment] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)  # records of one name merged in file order
    chunk_compression: set[str] = field(default_factory=set)  # "" for uncompressed chunks
    cut: bool = False
    cut_reason: str = ""
    valid_bytes: int = 0  # bytes up to the end of the last complete record of the data section
    file_bytes: int = 0


class _Collector:
    """Sorts the records of one pass into a Scan."""

    def __init__(self, scan: Scan) -> None:
        self.scan = scan
        self.schemas: dict[int, Schema] = {}
        self.by_id: dict[int, RawChannel] = {}

    def add(self, record: McapRecord, offset: int) -> None:
        scan = self.scan
        if isinstance(record, Message):
            channel = self.by_id.get(record.channel_id)
            if channel is None:
                raise BagError(f"{scan.path}: message on unknown channel {record.channel_id} before byte {offset}; "
                               "the file is not a readable MCAP bag")
            channel.log_time_ns.append(record.log_time)
            channel.publish_time_ns.append(record.publish_time)
            channel.data.append(record.data)
        elif isinstance(record, Chunk):
            scan.chunk_compression.add(record.compression)
            try:
                records = breakup_chunk(record, validate_crc=True)
            except Exception as exc:  # any decompressor's or reader's error: a corrupt chunk
                raise BagError(f"{scan.path}: chunk ending at byte {offset} does not decompress or fails its "
                               f"CRC check ({exc}); the file is not a readable MCAP bag") from None
            for inner in records:
                self.add(inner, offset)
        elif isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            schema = self.schemas.get(record.schema_id)
            channel = scan.channels.get(record.topic)
            if channel is None:
                channel = scan.channels[record.topic] = RawChannel(
                    record.topic, schema.name if schema else "", record.message_encoding,
                    schema.encoding if schema else "", schema.data.decode("utf-8", errors="replace") if schema else "")
            self.by_id[record.id] = channel
        elif isinstance(record, Attachment):
            scan.attachments[record.name] = RawAttachment(record.name, record.media_type, record.data)
        elif isinstance(record, Metadata):
            scan.metadata.setdefault(record.name, {}).update(record.metadata)


def scan_mcap(path: str | Path) -> Scan:
    """Read every schema, channel, message, attachment and metadata record of the MCAP file at `path`.

    Raises BagError naming the file and the problem when it is missing, unreadable, not MCAP, or
    corrupt before its end; a cut tail is not an error (see `Scan.cut`).
    """
    name = str(path)
    try:
        buf = Path(path).read_bytes()
    except FileNotFoundError:
        raise BagError(f"{name}: no such file; give the path of an .mcap bag") from None
    except IsADirectoryError:
        raise BagError(f"{name}: is a directory; give the path of an .mcap file") from None
    except OSError as exc:
        raise BagError(f"{name}: cannot be read ({exc.strerror})") from None
    if not buf:
        raise BagError(f"{name}: empty file, not an MCAP bag")
    if buf[:8] != MAGIC:
        raise BagError(f"{name}: not an MCAP file (it does not start with the MCAP magic bytes)")
    if len(buf) < 17 or buf[8] != OP_HEADER:
        raise BagError(f"{name}: no MCAP header record at byte 8; the file is not a readable MCAP bag")
    scan, stream = Scan(path=name, file_bytes=len(buf)), io.BytesIO(buf)
    collector, records, in_data = _Collector(scan), StreamReader(stream, emit_chunks=True).records, True
    while True:
        start = stream.tell()
        try:
            record = next(records)
        except StopIteration:
            break
        except _UNREADABLE as exc:
            if stream.tell() < len(buf):
                raise BagError(f"{name}: record at byte {start} cannot be read ({exc}); the file is not a readable "
                               "MCAP bag") from None
            if in_data:  # the last record runs past the end of the file
                scan.cut, scan.cut_reason = True, f"incomplete record at byte {scan.valid_bytes}, no DataEnd"
            break
        if isinstance(record, Header):
            scan.profile = record.profile
        collector.add(record, stream.tell())
        if isinstance(record, DataEnd):
            in_data = False
        elif in_data:
            scan.valid_bytes = stream.tell()
    if in_data and not scan.cut:
        scan.cut, scan.cut_reason = True, "file ends without a DataEnd record"
    return scan
