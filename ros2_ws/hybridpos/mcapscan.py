"""One pass over an MCAP file's data section, tolerant of a cut tail (ROS-free).

A recorder that was killed leaves no DataEnd, summary or footer, and its last record may be incomplete.
This scanner reads the file as a stream of records (opcode u8, length u64, body), decompresses chunks,
and stops at the first record that does not fit in the file: everything before it is recovered and the
scan is marked `cut`. A complete file ends its data section with DataEnd; of the summary after it only
the repeated schema and channel records are used.
Record layouts: https://mcap.dev/spec.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from hybridpos.errors import BagError

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_ATTACHMENT, OP_METADATA, OP_DATA_END = 0x09, 0x0C, 0x0F
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")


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
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    cut: bool = False
    cut_reason: str = ""
    valid_bytes: int = 0  # bytes up to the end of the last complete record read
    file_bytes: int = 0


class _Body:
    """Sequential reader of one record body (little-endian MCAP primitives)."""

    def __init__(self, buf: bytes | memoryview, pos: int) -> None:
        self.buf, self.pos = buf, pos

    def _unpack(self, fmt: str) -> int:
        (value,) = struct.unpack_from(fmt, self.buf, self.pos)
        self.pos += struct.calcsize(fmt)
        return int(value)

    def u16(self) -> int:
        return self._unpack("<H")

    def u32(self) -> int:
        return self._unpack("<I")

    def u64(self) -> int:
        return self._unpack("<Q")

    def raw(self, n: int) -> bytes:
        out = bytes(self.buf[self.pos : self.pos + n])
        self.pos += n
        return out

    def string(self) -> str:
        return self.raw(self.u32()).decode("utf-8", errors="replace")

    def string_map(self) -> dict[str, str]:
        end = self.u32() + self.pos
        out = {}
        while self.pos < end:
            key = self.string()
            out[key] = self.string()
        return out


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    """The chunk's records; ValueError when they do not decompress."""
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        try:
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        except zstandard.ZstdError as exc:
            raise ValueError(str(exc)) from None
    if compression == "lz4":
        import lz4.frame

        try:
            return bytes(lz4.frame.decompress(data))
        except RuntimeError as exc:
            raise ValueError(str(exc)) from None
    raise ValueError(f"unsupported chunk compression {compression!r}")


class _Scanner:
    def __init__(self, path: str) -> None:
        self.scan = Scan(path=path)
        self.schemas: dict[int, tuple[str, str, str]] = {}  # id -> (name, encoding, text)
        self.by_id: dict[int, RawChannel] = {}
        self.data_end: int | None = None  # offset of the DataEnd record once seen

    def fail(self, offset: int, problem: str) -> BagError:
        return BagError(f"{self.scan.path}: {problem} at byte {offset}; the file is not a readable MCAP bag")

    def records(self, buf: bytes, start: int, end: int, top: bool) -> bool:
        """Dispatch the records in buf[start:end]; True when the data section ended.

        After DataEnd only the summary follows: its schema and channel records are read too (a bag with
        no message has its channels only there); a cut in the summary loses nothing."""
        pos = start
        while pos < end:
            if pos + 9 > end:
                return self.truncated(pos, "incomplete record header", top)
            op, length = _RECORD.unpack_from(buf, pos)
            body, nxt = pos + 9, pos + 9 + length
            if nxt > end:
                return self.truncated(pos, f"incomplete record (opcode 0x{op:02x}, {length} bytes)", top)
            if op == 0:
                return self.truncated(pos, "invalid opcode 0x00", top)
            if op == OP_MESSAGE:
                cid, _seq, log_time, publish_time = _MESSAGE.unpack_from(buf, body)
                channel = self.by_id.get(cid)
                if channel is None:
                    raise self.fail(pos, f"message on unknown channel {cid}")
                channel.log_time_ns.append(log_time)
                channel.publish_time_ns.append(publish_time)
                channel.data.append(buf[body + 22 : nxt])
            elif op == OP_CHUNK:
                self.chunk(buf, body, nxt, pos)
            elif op == OP_DATA_END and top:
                self.data_end = pos
            elif op == OP_FOOTER and top:
                break
            else:
                self.other(op, _Body(buf, body), pos)
            pos = nxt
            if top and self.data_end is None:
                self.scan.valid_bytes = pos
        return self.data_end is not None

    def truncated(self, pos: int, reason: str, top: bool) -> bool:
        if not top:
            raise self.fail(pos, f"{reason} inside a chunk")
        if self.data_end is None:
            self.scan.cut, self.scan.cut_reason, self.scan.valid_bytes = True, reason, pos
        return True

    def chunk(self, buf: bytes, body: int, end: int, pos: int) -> None:
        r = _Body(buf, body)
        r.u64(), r.u64()  # message start/end time
        size, crc = r.u64(), r.u32()
        compression = r.string()
        length = r.u64()
        try:
            data = _decompress(bytes(buf[r.pos : r.pos + length]), compression, size)
        except ValueError as exc:
            raise self.fail(pos, f"chunk does not decompress ({exc})") from None
        if len(data) != size or (crc and zlib.crc32(data) != crc):
            raise self.fail(pos, "chunk fails its size/CRC check")
        self.records(data, 0, len(data), top=False)

    def other(self, op: int, r: _Body, pos: int) -> None:
        if op == OP_HEADER:
            self.scan.profile = r.string()
        elif op == OP_SCHEMA:
            sid, name, encoding = r.u16(), r.string(), r.string()
            self.schemas[sid] = (name, encoding, r.raw(r.u32()).decode("utf-8", errors="replace"))
        elif op == OP_CHANNEL:
            cid, sid, topic, encoding = r.u16(), r.u16(), r.string(), r.string()
            name, schema_encoding, text = self.schemas.get(sid, ("", "", ""))
            channel = self.scan.channels.get(topic)
            if channel is None:
                channel = self.scan.channels[topic] = RawChannel(topic, name, encoding, schema_encoding, text)
            self.by_id[cid] = channel
        elif op == OP_ATTACHMENT:
            r.u64(), r.u64()  # log/create time
            name, media_type = r.string(), r.string()
            self.scan.attachments[name] = RawAttachment(name, media_type, r.raw(r.u64()))
        elif op == OP_METADATA:
            name = r.string()
            self.scan.metadata.setdefault(name, {}).update(r.string_map())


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
    scanner = _Scanner(name)
    scanner.scan.file_bytes = len(buf)
    if len(buf) < 17 or buf[8] != OP_HEADER:
        raise scanner.fail(8, "no MCAP header record")
    if not scanner.records(buf, 8, len(buf), top=True):
        scanner.truncated(len(buf), "file ends without a DataEnd record", top=True)
    return scanner.scan
