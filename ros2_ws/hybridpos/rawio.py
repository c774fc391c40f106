"""The nodes' per-cycle messages as serialized CDR, to and from the core types (ROS-free).

rclpy publishes `bytes` as they are and hands `bytes` to a subscription created with raw=True, so on the
per-cycle path no Python message object is built, serialized or deserialized (`hybridpos bench graph` gives
the CPU per cycle of each node). Writers fill hybridpos.cdrwrite templates; readers are
hybridpos.cdrread.MessageReader walks. The bytes are the ones rclpy's serialize_message gives for the
messages hybridpos.rosio builds (tests/unit/test_rawio.py), so the topics, types and bytes on the wire stay
the contract's, and any ROS tool subscribing normally reads them.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np

from hybridpos import cdrread, cdrwrite
from hybridpos.contract import FRAME_ID, NS_PER_S
from hybridpos.pva import Pva, PvaSegment

stamp_of = cdrread.stamp  # the header stamp (or Clock.clock) of a message, ns


def _time_bytes(t_ns: int) -> bytes:
    return struct.pack("<iI", *divmod(t_ns, NS_PER_S))


class PvaWriter:
    """Two-point PVA commands (trajectory_msgs/JointTrajectory) over `joints`."""

    def __init__(self, joints: Sequence[str], frame_id: str = FRAME_ID) -> None:
        self._template = cdrwrite.Template(cdrwrite.joint_trajectory_layout(joints, frame_id=frame_id))

    def message(self, segment: PvaSegment) -> bytes:
        start, end = segment.start, segment.end
        return self._template.message(segment.t0_ns, {
            "p0": start.p, "v0": start.v, "a0": start.a, "p1": end.p, "v1": end.v, "a1": end.a,
            "t1": _time_bytes(round(segment.duration_s * NS_PER_S))})


class PvaReader:
    """The PvaSegment of a two-point command; ValueError when it is not one (or names other joints)."""

    def __init__(self, joints: Sequence[str]) -> None:
        self._reader = cdrread.MessageReader(cdrread.describe_joint_trajectory(joints))
        self._identity = list(range(len(joints)))

    def read(self, data: bytes) -> PvaSegment:
        perm, v = self._reader.read(data)
        if perm != self._identity:
            v = {k: a[perm] if isinstance(a, np.ndarray) and len(a) == len(perm) else a for k, a in v.items()}
        return PvaSegment(v["stamp"], v["t1"] / NS_PER_S, Pva(v["p0"], v["v0"], v["a0"]),
                          Pva(v["p1"], v["v1"], v["a1"]))


class JointStateWriter:
    """sensor_msgs/JointState over `joints` with the arrays `fields` set (position, velocity, effort)."""

    def __init__(self, joints: Sequence[str], fields: Sequence[str], frame_id: str = FRAME_ID) -> None:
        self._template = cdrwrite.Template(cdrwrite.joint_state_layout(joints, fields, frame_id))

    def message(self, stamp_ns: int, **arrays: np.ndarray) -> bytes:
        return self._template.message(stamp_ns, arrays)


class JointStateReader:
    """(stamp ns, {position, velocity, effort}) in the order of `joints`; an empty array reads as NaN."""

    def __init__(self, joints: Sequence[str]) -> None:
        self._reader = cdrread.MessageReader(cdrread.describe_joint_state(joints))
        self._n = len(joints)

    def read(self, data: bytes) -> tuple[int, dict[str, np.ndarray]]:
        perm, v = self._reader.read(data)
        return v["stamp"], {f: v[f][perm] if len(v[f]) else np.full(self._n, np.nan)
                            for f in ("position", "velocity", "effort")}


class ImuWriter:
    """sensor_msgs/Imu with only linear_acceleration set (as hybridpos.cdrwrite.imu_layout)."""

    def __init__(self, frame_id: str = FRAME_ID) -> None:
        self._template = cdrwrite.Template(cdrwrite.imu_layout(frame_id))

    def message(self, stamp_ns: int, linear_acceleration: np.ndarray) -> bytes:
        return self._template.message(stamp_ns, {"linear_acceleration": linear_acceleration})


class ImuReader:
    """(stamp ns, linear_acceleration (3,))."""

    def __init__(self) -> None:
        self._reader = cdrread.MessageReader(cdrread.describe_imu)

    def read(self, data: bytes) -> tuple[int, np.ndarray]:
        _, v = self._reader.read(data)
        return v["stamp"], v["acc"]


class Vector3Writer:
    """geometry_msgs/Vector3Stamped."""

    def __init__(self, frame_id: str = FRAME_ID) -> None:
        self._template = cdrwrite.Template(cdrwrite.vector3_stamped_layout(frame_id))

    def message(self, stamp_ns: int, vector: np.ndarray) -> bytes:
        return self._template.message(stamp_ns, {"vector": vector})


class ClockWriter:
    """rosgraph_msgs/Clock."""

    def __init__(self) -> None:
        self._template = cdrwrite.Template(cdrwrite.clock_layout())

    def message(self, stamp_ns: int) -> bytes:
        return self._template.message(stamp_ns, {})


class FineWriter:
    """Fine-sample clouds (sensor_msgs/PointCloud2, FLOAT64 x, y, z, t; hybridpos.rosio.fine_to_msg)."""

    def __init__(self, frame_id: str = FRAME_ID) -> None:
        self._frame_id = frame_id
        self._templates: dict[int, cdrwrite.Template] = {}

    def message(self, stamp_ns: int, t_rel_s: np.ndarray, points_m: np.ndarray) -> bytes:
        n = len(t_rel_s)
        if n not in self._templates:
            self._templates[n] = cdrwrite.Template(cdrwrite.fine_cloud_layout(n, self._frame_id))
        data = cdrwrite.fine_cloud_data(t_rel_s, points_m).tobytes()
        return self._templates[n].message(stamp_ns, {"data": data})


class FineReader:
    """(stamp ns, t_rel_s (n,), points_m (n, 3)) of a fine-sample cloud (any FLOAT64 x, y, z, t layout)."""

    def __init__(self) -> None:
        self._reader = cdrread.MessageReader(cdrread.describe_point_cloud_xyzt)

    def read(self, data: bytes) -> tuple[int, np.ndarray, np.ndarray]:
        (count, step, fields), v = self._reader.read(data)
        rows = v["data"].reshape(count, step)
        if step == 32 and fields == {"x": 0, "y": 8, "z": 16, "t": 24}:
            xyzt = rows.view("<f8")
            return v["stamp"], xyzt[:, 3].copy(), xyzt[:, :3].copy()
        x, y, z, t = cdrread.cloud_xyzt(rows, fields)
        return v["stamp"], t, np.stack([x, y, z], axis=1)
