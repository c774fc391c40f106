"""A bag cut by a killed recorder is recovered up to its last complete chunk; bad files raise BagError."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader

from hybridpos import cli
from hybridpos import contract as c
from hybridpos.bagio import BagInfo, load_recording, open_bag
from hybridpos.bagwriter import BagWriter
from hybridpos.errors import BagError
from tests.unit import bag_synth

CYCLES = 300


@pytest.fixture(scope="module")
def complete() -> bytes:
    buf = io.BytesIO()
    with BagWriter(buf, metadata={"strategy": "none"}, attachments={"program": "G1 X1\n"},
                   chunk_size=16 * 1024) as bag:
        for topic, data in bag_synth.cycles(CYCLES):
            bag.write(topic, data, 0)
    return buf.getvalue()


def chunk_ends(data: bytes) -> list[tuple[int, int, int]]:
    """(end offset, last log time, message count) of every chunk, from mcap's index and stream reader."""
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    out = []
    for ci in summary.chunk_indexes:
        end = ci.chunk_start_offset + ci.chunk_length
        out.append((end, ci.message_end_time, count_messages(data[ci.chunk_start_offset : end])))
    return out


def count_messages(records: bytes) -> int:
    """Message records in a run of records (chunks decompressed by mcap's stream reader)."""
    n = 0
    try:
        for record in StreamReader(io.BytesIO(records), skip_magic=True).records:
            n += isinstance(record, Message)
    except EndOfFile:  # the stream reader's way of saying it is done
        pass
    return n


@pytest.mark.parametrize("fraction", [0.3, 0.55, 0.8, 0.999])
def test_cut_bag_keeps_every_complete_chunk(complete: bytes, fraction: float, tmp_path: Path) -> None:
    ends = chunk_ends(complete)
    assert len(ends) > 5
    size = int(ends[-1][0] * fraction)  # inside the data section
    path = tmp_path / "cut.mcap"
    path.write_bytes(complete[:size])
    kept = [(t, n) for end, t, n in ends if end <= size]
    info = open_bag(path)
    assert info.cut and info.last_stamp_ns == kept[-1][0]
    assert sum(t.count for t in info.topics.values()) == sum(n for _t, n in kept)
    full = open_bag_bytes(complete, tmp_path)
    for name, topic in info.topics.items():  # each topic's messages are a prefix of the complete bag's
        assert info.messages[name].data == full.messages[name].data[: topic.count]
    assert info.attachment_text("program") == "G1 X1\n" and info.metadata["strategy"] == "none"
    rec = load_recording(path)
    assert rec.cut and rec.setpoint.stamps_ns[-1] <= kept[-1][0]


def test_cut_in_the_summary_loses_nothing(complete: bytes, tmp_path: Path) -> None:
    path = tmp_path / "summary_cut.mcap"
    summary_start = int.from_bytes(complete[-37 + 9 : -37 + 17], "little")  # from the footer record
    path.write_bytes(complete[: summary_start + 50])
    info = open_bag(path)
    assert not info.cut and info.topics[c.CLOCK.name].count == CYCLES


def open_bag_bytes(data: bytes, tmp_path: Path) -> BagInfo:
    path = tmp_path / "complete.mcap"
    path.write_bytes(data)
    return open_bag(path)


def test_bag_cut_before_its_first_chunk_has_attachments_but_no_messages(complete: bytes, tmp_path: Path) -> None:
    first_end = chunk_ends(complete)[0][0]
    path = tmp_path / "early.mcap"
    path.write_bytes(complete[: first_end - 10])
    info = open_bag(path)
    assert info.cut and not info.topics and info.last_stamp_ns is None
    assert info.attachment_text("program") == "G1 X1\n"


def test_inspect_says_where_a_cut_bag_ends(complete: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "cut.mcap"
    path.write_bytes(complete[: len(complete) // 2])
    info = open_bag(path)
    assert cli.main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"CUT: recovered up to {info.last_stamp_ns / 1e9:.6f} s" in out
    assert cli.main(["inspect", "--json", str(path)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["cut"] and report["recovered_up_to_ns"] == info.last_stamp_ns


def test_inspect_lists_gaps_on_per_cycle_topics(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "gap.mcap"
    skipped = 5 * bag_synth.PERIOD_NS
    with BagWriter(path, metadata={"control_period_ns": str(bag_synth.PERIOD_NS)}) as bag:
        for topic, data in bag_synth.cycles(10):
            stamp = int.from_bytes(data[4:8], "little") * c.NS_PER_S + int.from_bytes(data[8:12], "little")
            if not (topic == c.TCP_ERROR.name and stamp == skipped):
                bag.write(topic, data, 0)
    assert cli.main(["inspect", "--json", str(path)]) == 0
    topics = {t["topic"]: t for t in json.loads(capsys.readouterr().out)["topics"]}
    assert topics[c.TCP_ERROR.name]["gaps"] == [{"before_ns": 4 * bag_synth.PERIOD_NS,
                                                 "after_ns": 6 * bag_synth.PERIOD_NS}]
    assert topics[c.TCP_ACTUAL.name]["gaps"] == [] and "gaps" not in topics[c.DIAGNOSTICS.name]
    assert topics[c.TCP_ERROR.name]["count"] == 9 and topics[c.CLOCK.name]["rate_hz"] == pytest.approx(1000.0)
    assert cli.main(["inspect", str(path)]) == 0
    assert "1: 0.004000->0.006000" in capsys.readouterr().out


def test_bag_errors_name_the_file_and_the_problem(complete: bytes, tmp_path: Path) -> None:
    cases = {
        tmp_path / "missing.mcap": (None, "no such file"),
        tmp_path: (None, "is a directory"),
        tmp_path / "empty.mcap": (b"", "empty file"),
        tmp_path / "notes.txt": (b"G1 X1\n" * 10, "not an MCAP file"),
        tmp_path / "noheader.mcap": (complete[:8] + b"\x05" + complete[9:200], "no MCAP header record"),
    }
    first_chunk_end = chunk_ends(complete)[0][0]
    corrupt = bytearray(complete)
    corrupt[first_chunk_end - 500 : first_chunk_end - 400] = b"\xff" * 100  # inside the compressed data
    cases[tmp_path / "corrupt.mcap"] = (bytes(corrupt), "chunk")
    for path, (data, problem) in cases.items():
        if data is not None:
            path.write_bytes(data)
        with pytest.raises(BagError, match=problem) as err:
            open_bag(path)
        assert str(path) in str(err.value)
    assert cli.main(["inspect", str(tmp_path / "notes.txt")]) == 2


def test_a_complete_bag_reads_as_mcaps_indexed_reader_reads_it(complete: bytes, tmp_path: Path) -> None:
    info = open_bag_bytes(complete, tmp_path)
    by_topic: dict[str, list[bytes]] = {}
    for _schema, channel, message in make_reader(io.BytesIO(complete)).iter_messages(log_time_order=False):
        by_topic.setdefault(channel.topic, []).append(message.data)
    assert {name: ch.data for name, ch in info.messages.items() if ch.data} == by_topic
    assert not info.cut and info.recovered_bytes < info.file_bytes == len(complete)


def test_a_zero_filled_tail_is_a_cut(complete: bytes, tmp_path: Path) -> None:
    ends = chunk_ends(complete)
    path = tmp_path / "zeros.mcap"
    path.write_bytes(complete[: ends[2][0]] + bytes(4096))  # a preallocated file whose writer died
    info = open_bag(path)
    assert info.cut and info.recovered_bytes == ends[2][0]
    assert sum(t.count for t in info.topics.values()) == sum(n for _e, _t, n in ends[:3])


class FullDisk(io.BytesIO):
    """A file on a disk with `space` bytes left: a write that does not fit raises ENOSPC after writing what fits."""

    def __init__(self, space: int) -> None:
        super().__init__()
        self.space = space

    def write(self, data) -> int:  # type: ignore[no-untyped-def, override]
        room = self.space - self.tell()
        if len(data) > room:
            super().write(bytes(data)[:max(room, 0)])
            raise OSError(28, "No space left on device")
        return super().write(data)


def test_a_full_disk_raises_from_write_and_the_abandoned_bag_reads_up_to_its_last_chunk(tmp_path: Path) -> None:
    disk = FullDisk(space=60_000)
    bag = BagWriter(disk, attachments={"program": "G1 X1\n"}, chunk_size=16 * 1024)
    with pytest.raises(OSError, match="No space left"):
        for topic, data in bag_synth.cycles(CYCLES):
            bag.write(topic, data, 0)
    bag.abandon()
    assert disk.tell() == 60_000  # nothing was written after the failing chunk
    info = open_bag_bytes(disk.getvalue(), tmp_path)
    assert info.cut and info.last_complete_stamp_ns is not None
    assert 0 < info.last_complete_stamp_ns < CYCLES * bag_synth.PERIOD_NS
    assert info.attachment_text("program") == "G1 X1\n"
    setpoints = info.topics[c.SETPOINT.name].stamps_ns
    assert list(setpoints) == [k * bag_synth.PERIOD_NS for k in range(len(setpoints))]
