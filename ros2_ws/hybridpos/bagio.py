"""Reading hybridpos bags: `open_bag` (topics, counts, stamps, attachments, metadata, raw messages) and
`load_recording` (every contract topic decoded into the arrays of hybridpos.recording).

The file is read by mcap's StreamReader (hybridpos.mcapscan); a bag whose recorder was killed is recovered
up to its last complete record and marked `cut`. Decoding is vectorised per topic (hybridpos.cdrread).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from hybridpos import cdrread, contract, rosbag2meta
from hybridpos.bagwriter import (
    CONFIG_ATTACHMENT,
    CONTROL_PERIOD_KEY,
    METADATA_NAME,
    NAMESPACE_KEY,
    PROGRAM_ATTACHMENT,
    PROGRAM_NAME_KEY,
)
from hybridpos.errors import BagError
from hybridpos.mcapscan import RawAttachment, RawChannel, scan_mcap
from hybridpos.recording import Diagnostic, FineSeries, PvaSeries, Recording, VectorSeries

T = TypeVar("T")


@dataclass(frozen=True)
class TopicInfo:
    name: str
    type_name: str
    count: int
    stamps_ns: np.ndarray  # log times (header stamps for hybridpos bags), file order


@dataclass(frozen=True)
class BagInfo:
    """What a bag holds. `messages` keeps the raw CDR bodies (e.g. for replay); `metadata` is the hybridpos
    records', `rosbag2_text` the last rosbag2 record's serialized metadata ("" when absent; `rosbag2()`)."""

    path: str
    topics: dict[str, TopicInfo]
    attachments: dict[str, RawAttachment]
    metadata: dict[str, str]
    messages: dict[str, RawChannel]
    cut: bool
    cut_reason: str
    recovered_bytes: int
    file_bytes: int
    rosbag2_text: str
    chunk_compression: tuple[str, ...]

    def rosbag2(self) -> dict[str, Any]:
        """The bag's rosbag2 BagMetadata, parsed (empty when the bag has none)."""
        try:
            return rosbag2meta.parse(self.rosbag2_text) if self.rosbag2_text else {}
        except yaml.YAMLError as exc:
            raise BagError(f"{self.path}: the rosbag2 metadata record is not YAML ({exc})") from None

    def attachment_text(self, name: str) -> str:
        found = self.attachments.get(name)
        return found.data.decode("utf-8", errors="replace") if found else ""

    @property
    def last_stamp_ns(self) -> int | None:
        """Latest stamp in the bag (for a cut bag: how far it was recovered)."""
        ends = [int(t.stamps_ns.max()) for t in self.topics.values() if t.count]
        return max(ends) if ends else None

    @property
    def last_complete_stamp_ns(self) -> int | None:
        """Latest stamp that every per-cycle contract topic reached (None: some topic has no message)."""
        ends = [int(self.topics[t.name].stamps_ns.max()) if t.name in self.topics and self.topics[t.name].count
                else None for t in contract.PER_CYCLE_TOPICS]
        return None if None in ends else min(e for e in ends if e is not None)

    def control_period_ns(self) -> int | None:
        """T in ns: from the metadata, else the attached config, else the commonest stamp step."""
        if CONTROL_PERIOD_KEY in self.metadata:
            return int(self.metadata[CONTROL_PERIOD_KEY])
        config = self.attachment_text(CONFIG_ATTACHMENT)
        if config:
            timing = (yaml.safe_load(config) or {}).get("timing", {})
            if "control_period_s" in timing:
                return contract.seconds_to_ns(float(timing["control_period_s"]))
        steps = [np.diff(np.unique(self.topics[t.name].stamps_ns)) for t in contract.PER_CYCLE_TOPICS
                 if t.name in self.topics and t is not contract.CLOCK]
        steps = [s for s in steps if s.size]
        if not steps:
            return None
        values, counts = np.unique(np.concatenate(steps), return_counts=True)
        return int(values[np.argmax(counts)])


def stamp_gaps(stamps_ns: np.ndarray, period_ns: int) -> list[tuple[int, int]]:
    """Consecutive stamp pairs (before, after) whose step is not one control period (gap or repeat)."""
    s = np.sort(np.asarray(stamps_ns, dtype=np.int64))
    bad = np.flatnonzero(np.diff(s) != period_ns)
    return [(int(s[i]), int(s[i + 1])) for i in bad]


def open_bag(path: str | Path) -> BagInfo:
    """Scan the bag at `path` (BagError when it is missing, not MCAP or corrupt). The topics of a machine
    recorded under a namespace (NAMESPACE_KEY: /m1/machine/command) are keyed by their contract names
    (/machine/command); TopicInfo.name keeps the recorded one."""
    scan = scan_mcap(path)
    metadata = dict(scan.metadata.get(METADATA_NAME, {}))
    namespace = metadata.get(NAMESPACE_KEY, "").rstrip("/")

    def key(name: str) -> str:
        return name[len(namespace):] if namespace and name.startswith(namespace + "/") else name

    topics = {
        key(name): TopicInfo(name, ch.type_name, len(ch.data), np.asarray(ch.log_time_ns, dtype=np.int64))
        for name, ch in scan.channels.items()
    }
    channels = {key(name): ch for name, ch in scan.channels.items()}
    serialized = scan.metadata.get(rosbag2meta.METADATA_RECORD, {}).get(rosbag2meta.SERIALIZED_KEY, "")
    return BagInfo(str(path), topics, scan.attachments, metadata, channels,
                   scan.cut, scan.cut_reason, scan.valid_bytes, scan.file_bytes, serialized,
                   tuple(sorted(scan.chunk_compression)))


def _datas(info: BagInfo, topic: contract.Topic) -> list[bytes]:
    channel = info.messages.get(topic.name)
    if channel is None:
        return []
    if channel.message_encoding != "cdr":
        raise BagError(f"{info.path}: topic {topic.name} is encoded as {channel.message_encoding!r}, not cdr")
    if channel.type_name != topic.type_name:
        raise BagError(f"{info.path}: topic {topic.name} has type {channel.type_name}, the contract says "
                       f"{topic.type_name}")
    return channel.data


def _decode(info: BagInfo, topic: contract.Topic, decode: Callable[..., T], *args: object) -> T:
    """decode(raw bodies of `topic`, *args), with a decoding problem reported as BagError."""
    try:
        return decode(_datas(info, topic), *args)
    except ValueError as exc:
        raise BagError(f"{info.path}: topic {topic.name}: {exc}") from None


def _pva(d: dict[str, np.ndarray], topic: contract.Topic, period_ns: int, path: str) -> PvaSeries:
    if np.any(d["t1_ns"] != period_ns):
        raise BagError(f"{path}: topic {topic.name}: the second point is not at the control period "
                       f"{period_ns} ns")
    return PvaSeries(d["stamps_ns"], d["p0"], d["v0"], d["a0"], d["p1"], d["v1"], d["a1"])


def _diagnostics(datas: list[bytes]) -> tuple[Diagnostic, ...]:
    out = [Diagnostic(s.stamp_ns, s.hardware_id, s.level, s.name, s.message, s.values)
           for data in datas for s in cdrread.diagnostic_array(data)]
    return tuple(sorted(out, key=lambda d: d.stamp_ns))


def load_recording(path: str | Path) -> Recording:
    """Decode the bag at `path` into a Recording (SI units, integer-ns stamps, fine samples absolute).

    Diagnostic.node is the status' hardware_id. `extra` holds `status` (the /trajectory/status entries
    as Diagnostic), `clock_ns` (the /clock stamps) and, when recorded, `path_m` (the programmed path).
    """
    info = open_bag(path)
    period = info.control_period_ns()
    if period is None:
        raise BagError(f"{path}: cannot tell the control period (no {CONTROL_PERIOD_KEY} metadata, no config "
                       "attachment, fewer than two cycles)")
    c = contract

    def dec(topic: contract.Topic, decode: Callable[..., T], *args: object) -> T:
        return _decode(info, topic, decode, *args)

    scale = dec(c.LINEAR_SCALE, cdrread.joint_state, c.AXES)
    current = dec(c.DRIVE_CURRENT, cdrread.joint_state, c.AXES)
    acc = dec(c.ACCELEROMETER, cdrread.imu_linear_acceleration)
    extra: dict[str, object] = {
        "status": dec(c.STATUS, _diagnostics),
        "clock_ns": dec(c.CLOCK, cdrread.stamps),
    }
    if c.PATH.name in info.topics and info.topics[c.PATH.name].count:
        extra["path_m"] = dec(c.PATH, lambda datas: cdrread.path_positions(datas[-1]))
    return Recording(
        config_yaml=info.attachment_text(CONFIG_ATTACHMENT),
        program_name=info.metadata.get(PROGRAM_NAME_KEY, ""),
        program_text=info.attachment_text(PROGRAM_ATTACHMENT),
        metadata=dict(info.metadata),
        control_period_ns=period,
        setpoint=_pva(dec(c.SETPOINT, cdrread.joint_trajectory, c.AXES), c.SETPOINT, period, info.path),
        machine_command=_pva(dec(c.MACHINE_COMMAND, cdrread.joint_trajectory, c.AXES), c.MACHINE_COMMAND,
                             period, info.path),
        scanner_command=_pva(dec(c.SCANNER_COMMAND, cdrread.joint_trajectory, c.SCANNER_JOINTS),
                             c.SCANNER_COMMAND, period, info.path),
        scale_position=VectorSeries(scale["stamps_ns"], scale["position"]),
        scale_velocity=VectorSeries(scale["stamps_ns"], scale["velocity"]),
        specific_force=VectorSeries(acc["stamps_ns"], acc["values"]),
        drive_current=VectorSeries(current["stamps_ns"], current["effort"]),
        tcp_true=FineSeries(**dec(c.TCP_TRUE, cdrread.point_cloud_xyzt)),
        tcp_actual=FineSeries(**dec(c.TCP_ACTUAL, cdrread.point_cloud_xyzt)),
        scanner_state=VectorSeries(**dec(c.SCANNER_STATE, cdrread.vector3_stamped)),
        tcp_error=VectorSeries(**dec(c.TCP_ERROR, cdrread.vector3_stamped)),
        diagnostics=dec(c.DIAGNOSTICS, _diagnostics),
        cut=info.cut,
        extra=extra,
    )
