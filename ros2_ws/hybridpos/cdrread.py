"""Vectorised decoding of the contract's CDR messages with numpy (ROS-free).

Decoding message by message is slow (`hybridpos bench bagread`: the mousehole bag's per-cycle topics, 8660
messages, take 0.45-0.7 s with rosbags or mcap-ros2-support and 0.012 s here), and the messages of one topic
nearly always share one byte layout: the same joint names, sequence lengths and point fields. A `Cursor` walks the first
message (CDR: little-endian, each primitive aligned to its size counted from the end of the 4-byte
encapsulation header) and records two things: where the wanted values lie (`values`) and which bytes decide
the layout (`fixed`: sequence and string lengths, string contents, PointCloud2 field tables). Every message
whose fixed bytes equal the first's has the same layout, so its values are read for all of them at once as
columns of a (K, L) byte matrix. Messages that differ are decoded the same way in further groups.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridpos.contract import NS_PER_S

POINT_FIELD_FLOAT64 = 8  # sensor_msgs/PointField.FLOAT64


def _no_stamps() -> np.ndarray:
    return np.zeros(0, dtype=np.int64)


class Cursor:
    """Walks one serialized message; `values[name] = (offset, count, kind)`, `fixed` = layout byte ranges."""

    def __init__(self, data: bytes) -> None:
        if len(data) < 4 or data[1] != 1:
            raise ValueError("not a little-endian CDR message")
        self.data = data
        self.pos = 4
        self.fixed: list[tuple[int, int]] = []
        self.values: dict[str, tuple[int, int, str]] = {}

    def _align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def _take(self, size: int) -> int:
        start = self.pos
        self.pos += size
        if self.pos > len(self.data):
            raise ValueError(f"message ends at byte {len(self.data)}, field needs byte {self.pos}")
        return start

    def u8(self) -> int:
        start = self._take(1)
        self.fixed.append((start, self.pos))
        return self.data[start]

    def u32(self) -> int:
        self._align(4)
        start = self._take(4)
        self.fixed.append((start, self.pos))
        return int(struct.unpack_from("<I", self.data, start)[0])

    def string(self) -> str:
        n = self.u32()
        start = self._take(n)
        self.fixed.append((start, self.pos))
        return self.data[start : start + max(n - 1, 0)].decode("utf-8", errors="replace")

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.u32())]

    def value(self, name: str, kind: str, count: int) -> None:
        """Record `count` primitives of `kind` ('f8', 'time' = int32 sec + uint32 nanosec, 'u1').

        An empty sequence has no alignment padding (as Fast-CDR writes it).
        """
        size = {"f8": 8, "time": 8, "u1": 1}[kind]
        if count:
            self._align(4 if kind == "time" else size)
        self.values[name] = (self._take(size * count), count, kind)

    def skip(self, kind: str, count: int) -> None:
        """Step over values whose content does not matter."""
        size = {"f8": 8, "time": 8, "u1": 1}[kind]
        self._align(4 if kind == "time" else size)
        self._take(size * count)

    def f64_seq(self, name: str) -> int:
        n = self.u32()
        self.value(name, "f8", n)
        return n

    def header(self) -> str:
        """std_msgs/Header: the stamp becomes value 'stamp'; returns frame_id."""
        self.value("stamp", "time", 1)
        return self.string()


def _stamps(sec_nsec: np.ndarray) -> np.ndarray:
    pair = sec_nsec.reshape(-1, 2)
    return pair[:, 0].astype(np.int64) * NS_PER_S + pair[:, 1].astype(np.int64)


def _column(block: np.ndarray, offset: int, count: int, kind: str) -> np.ndarray:
    if kind == "u1":
        return block[:, offset : offset + count]
    raw = np.ascontiguousarray(block[:, offset : offset + 8 * count])
    if kind == "f8":
        return raw.view("<f8")
    sec = raw.view("<i4")[:, 0::2].astype(np.int64)
    return sec * NS_PER_S + raw.view("<u4")[:, 1::2].astype(np.int64)


@dataclass(frozen=True)
class Group:
    """Messages of one layout: their indices in the input, what `describe` returned, value columns."""

    index: np.ndarray
    info: Any
    columns: dict[str, np.ndarray]


def decode_groups(datas: Sequence[bytes], describe: Callable[[Cursor], Any]) -> list[Group]:
    """Split messages into layout groups and read every value recorded by `describe` for each group."""
    lengths = np.fromiter((len(d) for d in datas), dtype=np.int64, count=len(datas))
    remaining = np.arange(len(datas))
    groups = []
    while remaining.size:
        first = datas[int(remaining[0])]
        cursor = Cursor(first)
        info = describe(cursor)
        candidates = remaining[lengths[remaining] == len(first)]
        block = np.frombuffer(b"".join(datas[i] for i in candidates), dtype=np.uint8).reshape(-1, len(first))
        cols = np.zeros(len(first), dtype=bool)
        for start, end in cursor.fixed:
            cols[start:end] = True
        same = (block[:, cols] == block[0, cols]).all(axis=1)
        members, block = candidates[same], block[same]
        columns = {name: _column(block, *where) for name, where in cursor.values.items()}
        groups.append(Group(members, info, columns))
        remaining = np.setdiff1d(remaining, members, assume_unique=True)
    return groups


def _order(groups: list[Group], names: Sequence[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Concatenate the groups' columns `names`, sorted by stamp (ties in input order)."""
    index = np.concatenate([g.index for g in groups])
    cols = {n: np.concatenate([g.columns[n] for g in groups]) for n in names}
    order = np.lexsort((index, cols["stamp"].reshape(-1)))
    return cols["stamp"].reshape(-1)[order], {n: c[order] for n, c in cols.items() if n != "stamp"}


def _permutation(names: Sequence[str], joints: Sequence[str]) -> list[int]:
    if sorted(names) != sorted(joints):
        raise ValueError(f"joint names {list(names)} are not {list(joints)}")
    return [list(names).index(j) for j in joints]


# --- the contract's message types -------------------------------------------------------------


def stamps(datas: Sequence[bytes]) -> np.ndarray:
    """Leading stamps (header.stamp, or rosgraph_msgs/Clock.clock) of any contract messages, ns."""
    if not datas:
        return np.zeros(0, dtype=np.int64)
    heads = np.frombuffer(b"".join(d[4:12] for d in datas), dtype=np.uint8).reshape(-1, 8)
    return _column(heads, 0, 1, "time").reshape(-1)


def describe_joint_trajectory(joints: Sequence[str]) -> Callable[[Cursor], list[int]]:
    """The walk of a two-point trajectory_msgs/JointTrajectory: values stamp, p0 v0 a0 p1 v1 a1 (joint order
    of the message), effort0/1, t0/t1; returns the permutation into `joints`."""

    def describe(c: Cursor) -> list[int]:
        c.header()
        perm = _permutation(c.strings(), joints)
        points = c.u32()
        if points != 2:
            raise ValueError(f"a command has {points} points, the contract needs 2 (t_k and t_k+1)")
        for i in range(2):
            for f in ("p", "v", "a"):
                if c.f64_seq(f"{f}{i}") != len(joints):
                    raise ValueError(f"point {i} has a PVA array of the wrong length")
            c.f64_seq(f"effort{i}")
            c.value(f"t{i}", "time", 1)
        return perm

    return describe


def describe_joint_state(joints: Sequence[str]) -> Callable[[Cursor], list[int]]:
    """The walk of a sensor_msgs/JointState: values stamp, position, velocity, effort (each empty or one per
    joint); returns the permutation into `joints`."""

    def describe(c: Cursor) -> list[int]:
        c.header()
        perm = _permutation(c.strings(), joints)
        for f in ("position", "velocity", "effort"):
            if c.f64_seq(f) not in (0, len(joints)):
                raise ValueError(f"JointState.{f} has the wrong length")
        return perm

    return describe


def describe_imu(c: Cursor) -> None:
    """sensor_msgs/Imu: values stamp and acc (linear_acceleration)."""
    c.header()
    c.skip("f8", 4 + 9 + 3 + 9)  # orientation, its covariance, angular velocity, its covariance
    c.value("acc", "f8", 3)


def describe_vector3_stamped(c: Cursor) -> None:
    """geometry_msgs/Vector3Stamped: values stamp and vec."""
    c.header()
    c.value("vec", "f8", 3)


def describe_point_cloud_xyzt(c: Cursor) -> tuple[int, int, dict[str, int]]:
    """sensor_msgs/PointCloud2 with FLOAT64 fields x, y, z, t: value data; returns (points, point_step,
    {field: byte offset in a point})."""
    c.header()
    height, width = c.u32(), c.u32()
    fields = {}
    for _ in range(c.u32()):
        name, offset, datatype, count = c.string(), c.u32(), c.u8(), c.u32()
        fields[name] = offset if datatype == POINT_FIELD_FLOAT64 and count == 1 else -1
    if c.u8():
        raise ValueError("big-endian PointCloud2 data")
    step, _row_step = c.u32(), c.u32()
    if step < 32:
        raise ValueError(f"PointCloud2 point_step {step} is too small for four FLOAT64 fields")
    missing = [f for f in "xyzt" if fields.get(f, -1) < 0]
    if missing:
        raise ValueError(f"PointCloud2 lacks FLOAT64 fields {missing}")
    n = c.u32()
    if n != height * width * step:
        raise ValueError(f"PointCloud2 data has {n} bytes for {height}x{width} points of {step} bytes")
    c.value("data", "u1", n)
    return height * width, step, fields


def cloud_xyzt(rows: np.ndarray, fields: dict[str, int]) -> list[np.ndarray]:
    """x, y, z, t columns of PointCloud2 points given as a (N, point_step) byte matrix."""
    return [np.ascontiguousarray(rows[:, fields[f] : fields[f] + 8]).view("<f8")[:, 0] for f in "xyzt"]


def joint_trajectory(datas: Sequence[bytes], joints: Sequence[str]) -> dict[str, np.ndarray]:
    """trajectory_msgs/JointTrajectory with two points: stamps (K,), p0 v0 a0 p1 v1 a1 (K, n), t1_ns (K,)."""

    describe = describe_joint_trajectory(joints)
    groups = decode_groups(datas, describe)
    for g in groups:
        for f in ("p0", "v0", "a0", "p1", "v1", "a1"):
            g.columns[f] = g.columns[f][:, g.info]
    pva = ["p0", "v0", "a0", "p1", "v1", "a1"]
    if not groups:
        return {"stamps_ns": _no_stamps(), **_empty(pva, len(joints)), "t1_ns": _no_stamps()}
    stamp, cols = _order(groups, ["stamp", *pva, "t1"])
    t1 = cols.pop("t1").reshape(-1)
    return {"stamps_ns": stamp, **cols, "t1_ns": t1}


def joint_state(datas: Sequence[bytes], joints: Sequence[str]) -> dict[str, np.ndarray]:
    """sensor_msgs/JointState: stamps (K,), position, velocity, effort (K, n), NaN where a field is empty."""

    describe = describe_joint_state(joints)
    groups = decode_groups(datas, describe)
    for g in groups:
        for f in ("position", "velocity", "effort"):
            col = g.columns[f]
            g.columns[f] = col[:, g.info] if col.shape[1] else np.full((len(g.index), len(joints)), np.nan)
    names = ["position", "velocity", "effort"]
    if not groups:
        return {"stamps_ns": _no_stamps(), **_empty(names, len(joints))}
    stamp, cols = _order(groups, ["stamp", *names])
    return {"stamps_ns": stamp, **cols}


def imu_linear_acceleration(datas: Sequence[bytes]) -> dict[str, np.ndarray]:
    """sensor_msgs/Imu: stamps (K,) and linear_acceleration (K, 3)."""

    return _simple(datas, describe_imu, "acc")


def vector3_stamped(datas: Sequence[bytes]) -> dict[str, np.ndarray]:
    """geometry_msgs/Vector3Stamped: stamps (K,) and values (K, 3)."""

    return _simple(datas, describe_vector3_stamped, "vec")


def _simple(datas: Sequence[bytes], describe: Callable[[Cursor], None], name: str) -> dict[str, np.ndarray]:
    groups = decode_groups(datas, describe)
    if not groups:
        return {"stamps_ns": _no_stamps(), "values": np.zeros((0, 3))}
    stamp, cols = _order(groups, ["stamp", name])
    return {"stamps_ns": stamp, "values": cols[name]}


def _empty(names: Sequence[str], n: int) -> dict[str, np.ndarray]:
    return {k: np.zeros((0, n)) for k in names}


def point_cloud_xyzt(datas: Sequence[bytes]) -> dict[str, np.ndarray]:
    """sensor_msgs/PointCloud2 with FLOAT64 fields x, y, z, t (t in s relative to header.stamp).

    Returns `times_ns` (N,) = stamp + round(t·1e9) and `points_m` (N, 3), messages in stamp order and
    points in message order.
    """

    groups = decode_groups(datas, describe_point_cloud_xyzt)
    msg_stamp, msg_index, times, points = [], [], [], []
    for g in groups:
        count, step, fields = g.info
        rows = np.ascontiguousarray(g.columns["data"]).reshape(-1, step)
        xyzt = cloud_xyzt(rows, fields)
        stamp = np.repeat(g.columns["stamp"].reshape(-1), count)
        msg_stamp.append(stamp)
        msg_index.append(np.repeat(g.index, count))
        times.append(stamp + np.round(xyzt[3] * NS_PER_S).astype(np.int64))
        points.append(np.stack(xyzt[:3], axis=1))
    if not groups:
        return {"times_ns": _no_stamps(), "points_m": np.zeros((0, 3))}
    order = np.lexsort((np.concatenate(msg_index), np.concatenate(msg_stamp)))  # stable within a message
    return {"times_ns": np.concatenate(times)[order], "points_m": np.concatenate(points)[order]}


def path_positions(data: bytes) -> np.ndarray:
    """nav_msgs/Path: the poses' positions (N, 3)."""
    c = Cursor(data)
    c.header()
    n = c.u32()
    for i in range(n):
        c.header()
        c.value(str(i), "f8", 3)
        c.skip("f8", 4)
    flat = np.frombuffer(data, dtype=np.uint8)[None, :]
    return np.array([_column(flat, *c.values[str(i)])[0] for i in range(n)]).reshape(n, 3)


@dataclass(frozen=True)
class Status:
    """One diagnostic_msgs/DiagnosticStatus with its array's stamp."""

    stamp_ns: int
    level: int
    name: str
    message: str
    hardware_id: str
    values: dict[str, str]


def diagnostic_array(data: bytes) -> list[Status]:
    """diagnostic_msgs/DiagnosticArray: every status in the message."""
    c = Cursor(data)
    c.header()
    stamp = int(_column(np.frombuffer(data, np.uint8)[None, :], *c.values["stamp"])[0, 0])
    out = []
    for _ in range(c.u32()):
        level = c.u8()
        name, message, hardware_id = c.string(), c.string(), c.string()
        values = {}
        for _ in range(c.u32()):
            key = c.string()
            values[key] = c.string()
        out.append(Status(stamp, level, name, message, hardware_id, values))
    return out


def _merged(ranges: list[tuple[int, int]]) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for start, end in sorted(ranges):
        if out and start <= out[-1][1]:
            out[-1] = (out[-1][0], max(end, out[-1][1]))
        else:
            out.append((start, end))
    return out


class MessageReader:
    """Single messages of one topic, one at a time (the nodes' per-cycle path): the first message is walked
    by `describe` (one of the describe_* functions); a later one with the same length and the same layout
    bytes is read at the same offsets (every float64 value in one gather), any other is walked again. `read`
    returns (what `describe` returned, {value name: float64 or uint8 array (a copy), or int ns for a 'time'
    value})."""

    def __init__(self, describe: Callable[[Cursor], Any]) -> None:
        self._describe = describe
        self._ref = b""
        self._fixed: list[tuple[int, int]] = []
        self._info: Any = None
        self._gather = np.zeros(0, dtype=np.intp)  # the bytes of every f8 value, in order
        self._f8: list[tuple[str, int, int]] = []  # (name, first, end) in the gathered float64 values
        self._other: list[tuple[str, int, int, str]] = []  # (name, offset, count, kind) of time and u1 values

    def _walk(self, data: bytes) -> None:
        cursor = Cursor(data)
        self._info = self._describe(cursor)
        self._ref, self._fixed = data, _merged(cursor.fixed)
        gather, self._f8, self._other, n = [], [], [], 0
        for name, (offset, count, kind) in cursor.values.items():
            if kind == "f8":
                gather.append(np.arange(offset, offset + 8 * count))
                self._f8.append((name, n, n + count))
                n += count
            else:
                self._other.append((name, offset, count, kind))
        self._gather = np.concatenate(gather) if gather else np.zeros(0, dtype=np.intp)

    def read(self, data: bytes) -> tuple[Any, dict[str, Any]]:
        ref = self._ref
        if len(data) != len(ref) or not all(data[a:b] == ref[a:b] for a, b in self._fixed):
            self._walk(data)
        f8 = np.frombuffer(data, dtype=np.uint8)[self._gather].view("<f8")
        out: dict[str, Any] = {name: f8[first:end] for name, first, end in self._f8}
        for name, offset, count, kind in self._other:
            if kind == "time":
                sec, nanosec = struct.unpack_from("<iI", data, offset)
                out[name] = sec * NS_PER_S + nanosec
            else:
                out[name] = np.frombuffer(data, dtype=np.uint8, count=count, offset=offset).copy()
        return self._info, out


def stamp(data: bytes, offset: int = 4) -> int:
    """The builtin_interfaces/Time at byte `offset` of one message (4: header.stamp or Clock.clock)."""
    sec, nanosec = struct.unpack_from("<iI", data, offset)
    return int(sec * NS_PER_S + nanosec)
