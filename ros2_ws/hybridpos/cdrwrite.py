"""Serialization of the contract's messages to CDR with numpy, vectorised per topic (ROS-free).

The counterpart of hybridpos.cdrread. CDR as rmw writes it: the 4-byte encapsulation header 00 01 00 00
(CDR_LE), then each primitive little-endian and aligned to its size counted from the end of that header
(zero padding), strings as uint32 length (with the NUL) + bytes + NUL, sequences as uint32 count + items.

The messages of one topic share one byte layout in a run (same frame, joint names, sequence lengths), and
only numbers change from cycle to cycle. A `Layout` writes the first message and remembers where each
varying value lies (`slots`); `Layout.rows` then writes all K messages at once as a (K, L) byte matrix:
the first message repeated, the slots overwritten column-wise. Building one rclpy message per cycle and
calling rclpy.serialization.serialize_message gives the same bytes (a unit test checks) but costs far more
per message (hybridpos.bench.batch_speed measures both).
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence

import numpy as np

from hybridpos.contract import FRAME_ID, NS_PER_S

CDR_LE_HEADER = b"\x00\x01\x00\x00"
POINT_FIELD_FLOAT64 = 8  # sensor_msgs/PointField.FLOAT64
FINE_FIELDS = ("x", "y", "z", "t")
STAMP = "stamp"


class Layout:
    """One message under construction; `slots[name] = (byte offset, byte count)` of each varying value."""

    def __init__(self) -> None:
        self.buf = bytearray(CDR_LE_HEADER)
        self.slots: dict[str, tuple[int, int]] = {}

    def _align(self, n: int) -> None:
        self.buf += bytes(-(len(self.buf) - 4) % n)

    def _pack(self, fmt: str, size: int, *values: object) -> int:
        self._align(size)
        start = len(self.buf)
        self.buf += struct.pack(fmt, *values)
        return start

    def u8(self, value: int) -> None:
        self.buf.append(value)

    def u32(self, value: int) -> None:
        self._pack("<I", 4, value)

    def f64(self, value: float, slot: str | None = None) -> None:
        start = self._pack("<d", 8, value)
        if slot:
            self.slots[slot] = (start, 8)

    def time(self, t_ns: int, slot: str | None = None) -> None:
        """builtin_interfaces/Time or Duration: int32 sec, uint32 nanosec."""
        start = self._pack("<iI", 4, *divmod(t_ns, NS_PER_S))
        if slot:
            self.slots[slot] = (start, 8)

    def string(self, text: str) -> None:
        raw = text.encode() + b"\x00"
        self.u32(len(raw))
        self.buf += raw

    def strings(self, texts: Sequence[str]) -> None:
        self.u32(len(texts))
        for text in texts:
            self.string(text)

    def f64_array(self, values: np.ndarray, slot: str | None = None, *, sequence: bool = True) -> None:
        """float64[] (sequence=True) or float64[N]: the values start 8-aligned (an empty sequence is its
        count alone, as rmw writes it)."""
        values = np.asarray(values, dtype="<f8").reshape(-1)
        if sequence:
            self.u32(len(values))
        if len(values):
            self._align(8)
        if slot:
            self.slots[slot] = (len(self.buf), 8 * len(values))
        self.buf += values.tobytes()

    def u8_sequence(self, data: bytes, slot: str | None = None) -> None:
        self.u32(len(data))
        if slot:
            self.slots[slot] = (len(self.buf), len(data))
        self.buf += data

    def header(self, t_ns: int, frame_id: str = FRAME_ID) -> None:
        """std_msgs/Header, its stamp in the slot `stamp`."""
        self.time(t_ns, STAMP)
        self.string(frame_id)

    def data(self) -> bytes:
        return bytes(self.buf)

    def rows(self, stamps_ns: np.ndarray, values: Mapping[str, np.ndarray]) -> np.ndarray:
        """(K, L) uint8: this message with the stamp and each slot replaced by row k of its values."""
        stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
        out = np.tile(np.frombuffer(self.buf, dtype=np.uint8), (len(stamps_ns), 1))
        sec, nanosec = np.divmod(stamps_ns, NS_PER_S)
        stamp = np.empty((len(stamps_ns), 2), dtype="<u4")
        stamp[:, 0], stamp[:, 1] = sec.astype("<i4").view("<u4"), nanosec
        for name, column in ((STAMP, stamp), *values.items()):
            start, size = self.slots[name]
            block = np.ascontiguousarray(column).reshape(len(stamps_ns), -1).view(np.uint8)
            if block.shape[1] != size:
                raise ValueError(f"slot {name} holds {size} bytes per message, got {block.shape[1]}")
            out[:, start : start + size] = block
        return out


def _f64(values: np.ndarray) -> np.ndarray:
    return np.asarray(values, dtype="<f8")


# --- one function per contract type: K messages of one topic as a (K, L) byte matrix ------------------


def clock_layout() -> Layout:
    """rosgraph_msgs/Clock."""
    layout = Layout()
    layout.time(0, STAMP)
    return layout


def clock_rows(stamps_ns: np.ndarray) -> np.ndarray:
    return clock_layout().rows(stamps_ns, {})


def joint_state_layout(names: Sequence[str], fields: Sequence[str], frame_id: str = FRAME_ID) -> Layout:
    """sensor_msgs/JointState with the arrays `fields` (among position, velocity, effort) set, the others empty."""
    layout = Layout()
    layout.header(0, frame_id)
    layout.strings(names)
    for field in ("position", "velocity", "effort"):
        layout.f64_array(np.zeros(len(names)) if field in fields else np.zeros(0), field)
    return layout


def joint_state_rows(stamps_ns: np.ndarray, names: Sequence[str], **columns: np.ndarray) -> np.ndarray:
    """sensor_msgs/JointState; `columns` among position, velocity, effort, each (K, n); the others empty."""
    k = len(stamps_ns)
    return joint_state_layout(names, tuple(columns)).rows(stamps_ns, {f: _f64(v).reshape(k, -1)
                                                                      for f, v in columns.items()})


def imu_layout(frame_id: str = FRAME_ID) -> Layout:
    """sensor_msgs/Imu with only linear_acceleration set (identity orientation, covariance[0] = −1)."""
    layout = Layout()
    layout.header(0, frame_id)
    for v in (0.0, 0.0, 0.0, 1.0):  # orientation x, y, z, w
        layout.f64(v)
    layout.f64_array(np.array([-1.0] + [0.0] * 8), sequence=False)
    layout.f64_array(np.zeros(3), sequence=False)  # angular_velocity
    layout.f64_array(np.zeros(9), sequence=False)
    layout.f64_array(np.zeros(3), "linear_acceleration", sequence=False)
    layout.f64_array(np.zeros(9), sequence=False)
    return layout


def imu_rows(stamps_ns: np.ndarray, linear_acceleration: np.ndarray) -> np.ndarray:
    return imu_layout().rows(stamps_ns, {"linear_acceleration": _f64(linear_acceleration)})


def vector3_stamped_layout(frame_id: str = FRAME_ID) -> Layout:
    """geometry_msgs/Vector3Stamped."""
    layout = Layout()
    layout.header(0, frame_id)
    layout.f64_array(np.zeros(3), "vector", sequence=False)
    return layout


def vector3_stamped_rows(stamps_ns: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    return vector3_stamped_layout().rows(stamps_ns, {"vector": _f64(vectors)})


def fine_cloud_layout(n: int, frame_id: str = FRAME_ID) -> Layout:
    """sensor_msgs/PointCloud2 of n fine samples (FLOAT64 x, y, z, t; see hybridpos.rosio); slot `data`."""
    step = 8 * len(FINE_FIELDS)
    layout = Layout()
    layout.header(0, frame_id)
    layout.u32(1)
    layout.u32(n)
    layout.u32(len(FINE_FIELDS))
    for i, name in enumerate(FINE_FIELDS):
        layout.string(name)
        layout.u32(8 * i)
        layout.u8(POINT_FIELD_FLOAT64)
        layout.u32(1)
    layout.u8(0)  # is_bigendian
    layout.u32(step)
    layout.u32(step * n)
    layout.u8_sequence(bytes(step * n), "data")
    layout.u8(1)  # is_dense
    return layout


def fine_cloud_data(t_rel_s: np.ndarray, points_m: np.ndarray) -> np.ndarray:
    """The (..., n, 4) float64 x, y, z, t block of fine clouds: points_m (..., n, 3), t_rel_s (n,)."""
    points_m = np.asarray(points_m)
    data = np.empty((*points_m.shape[:-1], 4), dtype="<f8")
    data[..., :3] = points_m
    data[..., 3] = t_rel_s
    return data


def fine_cloud_rows(stamps_ns: np.ndarray, t_rel_s: np.ndarray, points_m: np.ndarray) -> np.ndarray:
    """K fine clouds; t_rel_s (n,) is the same in every message; points_m is (K·n, 3), message after message."""
    k, n = len(stamps_ns), len(t_rel_s)
    data = fine_cloud_data(t_rel_s, np.asarray(points_m).reshape(k, n, 3))
    return fine_cloud_layout(n).rows(stamps_ns, {"data": data})


def joint_trajectory_layout(names: Sequence[str], duration_ns: int = 0, frame_id: str = FRAME_ID) -> Layout:
    """trajectory_msgs/JointTrajectory with two PVA points (time_from_start 0 and `duration_ns`, slot `t1`);
    slots p0 v0 a0 p1 v1 a1."""
    layout = Layout()
    layout.header(0, frame_id)
    layout.strings(names)
    layout.u32(2)
    for i, t_ns in enumerate((0, duration_ns)):
        for quantity in ("p", "v", "a"):
            layout.f64_array(np.zeros(len(names)), f"{quantity}{i}")
        layout.f64_array(np.zeros(0))  # effort
        layout.time(t_ns, f"t{i}")
    return layout


def joint_trajectory_rows(stamps_ns: np.ndarray, names: Sequence[str], duration_ns: int,
                          start: tuple[np.ndarray, np.ndarray, np.ndarray],
                          end: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """K two-point commands; `start` and `end` are (p, v, a), each (K, n)."""
    values = {f"{quantity}{i}": _f64(column) for i, point in enumerate((start, end))
              for quantity, column in zip(("p", "v", "a"), point)}
    return joint_trajectory_layout(names, duration_ns).rows(stamps_ns, values)


def diagnostic_array(stamp_ns: int, statuses: Sequence[tuple[int, str, str, str, Mapping[str, str]]]) -> bytes:
    """diagnostic_msgs/DiagnosticArray of (level, name, message, hardware_id, values) statuses."""
    layout = Layout()
    layout.header(stamp_ns, "")
    layout.u32(len(statuses))
    for level, name, message, hardware_id, values in statuses:
        layout.u8(level)
        for text in (name, message, hardware_id):
            layout.string(text)
        layout.u32(len(values))
        for key, value in values.items():
            layout.string(key)
            layout.string(value)
    return layout.data()


def path(points_m: np.ndarray, frame_id: str = FRAME_ID) -> bytes:
    """nav_msgs/Path at stamp 0: one PoseStamped (stamp 0, identity orientation) per point (N, 3)."""
    layout = Layout()
    layout.header(0, frame_id)
    layout.u32(len(points_m))
    for p in np.asarray(points_m, dtype=float):
        layout.header(0, frame_id)
        layout.f64_array(p, sequence=False)
        layout.f64_array(np.array([0.0, 0.0, 0.0, 1.0]), sequence=False)
    return layout.data()


def transform_rows(stamps_ns: np.ndarray, parents: Sequence[str], children: Sequence[str], translations_m: np.ndarray,
                   rotations_xyzw: np.ndarray) -> np.ndarray:
    """tf2_msgs/TFMessage of one TransformStamped per child (from its parent), all stamped t_k (at least
    one); translations (K, F, 3) in m and rotations (K, F, 4) as x, y, z, w."""
    layout = Layout()
    layout.u32(len(children))
    for i, (parent, child) in enumerate(zip(parents, children)):
        layout.time(0, STAMP if i == 0 else f"stamp{i}")
        layout.string(parent)
        layout.string(child)
        layout.f64_array(np.zeros(3), f"t{i}", sequence=False)
        layout.f64_array(np.zeros(4), f"q{i}", sequence=False)
    rows = layout.rows(stamps_ns, {**{f"t{i}": _f64(translations_m[:, i]) for i in range(len(children))},
                                   **{f"q{i}": _f64(rotations_xyzw[:, i]) for i in range(len(children))}})
    first, size = layout.slots[STAMP]
    for i in range(1, len(children)):  # every transform carries the message's stamp
        start, _ = layout.slots[f"stamp{i}"]
        rows[:, start : start + size] = rows[:, first : first + size]
    return rows


def string(text: str) -> bytes:
    """std_msgs/String."""
    layout = Layout()
    layout.string(text)
    return layout.data()


class Template:
    """One message of a Layout written again per cycle with a new stamp and new slot values: the nodes'
    per-cycle path (a copy of the first message's bytes, the slots overwritten; no message object)."""

    def __init__(self, layout: Layout) -> None:
        self._buf = layout.data()
        self._slots = dict(layout.slots)
        self._stamp = layout.slots[STAMP][0]

    def message(self, stamp_ns: int, values: Mapping[str, np.ndarray | bytes]) -> bytes:
        """The message stamped `stamp_ns` with each slot's value (float64 values or raw bytes)."""
        buf = bytearray(self._buf)
        struct.pack_into("<iI", buf, self._stamp, *divmod(stamp_ns, NS_PER_S))
        for name, value in values.items():
            start, size = self._slots[name]
            raw = value if isinstance(value, bytes) else np.asarray(value, dtype="<f8").tobytes()
            if len(raw) != size:
                raise ValueError(f"slot {name} holds {size} bytes per message, got {len(raw)}")
            buf[start : start + size] = raw
        return bytes(buf)
