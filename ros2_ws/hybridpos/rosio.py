"""rclpy side of the contract: QoS profiles, message classes, and the message <-> core-type conversions.

Only node wrappers, the recorder and replay import this module; cores never do.
"""

from __future__ import annotations

import array
import importlib
from functools import cache
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import TransformStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2, PointField
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from hybridpos.contract import FRAME_ID, NS_PER_S, QosSpec, Topic, join_stamp, split_stamp
from hybridpos.pva import Pva, PvaSegment

FINE_FIELDS = ("x", "y", "z", "t")
FINE_POINT_STEP = 8 * len(FINE_FIELDS)


def qos_profile(spec: QosSpec) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local else DurabilityPolicy.VOLATILE,
    )


@cache
def msg_class(type_name: str) -> Any:
    """The Python class of 'pkg/msg/Type'."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def topic_class(topic: Topic) -> Any:
    return msg_class(topic.type_name)


def to_time(t_ns: int) -> Time:
    sec, nanosec = split_stamp(t_ns)
    return Time(sec=sec, nanosec=nanosec)


def from_time(stamp: Time) -> int:
    return join_stamp(stamp.sec, stamp.nanosec)


# --- two-point PVA (trajectory_msgs/JointTrajectory) ---------------------------------------------


def _point(pva: Pva, t_ns: int) -> JointTrajectoryPoint:
    sec, nanosec = split_stamp(t_ns)
    return JointTrajectoryPoint(
        positions=array.array("d", pva.p.tobytes()), velocities=array.array("d", pva.v.tobytes()),
        accelerations=array.array("d", pva.a.tobytes()), time_from_start=Duration(sec=sec, nanosec=nanosec))


def pva_to_msg(segment: PvaSegment, joint_names: tuple[str, ...], frame_id: str = FRAME_ID) -> JointTrajectory:
    msg = JointTrajectory(joint_names=list(joint_names))
    msg.header.stamp = to_time(segment.t0_ns)
    msg.header.frame_id = frame_id
    msg.points = [_point(segment.start, 0), _point(segment.end, round(segment.duration_s * NS_PER_S))]
    return msg


def _pva(point: JointTrajectoryPoint) -> Pva:
    return Pva(np.array(point.positions), np.array(point.velocities), np.array(point.accelerations))


def msg_to_pva(msg: JointTrajectory) -> PvaSegment:
    """The PvaSegment of a two-point command; ValueError when it is not one."""
    if len(msg.points) != 2:
        raise ValueError(f"expected a two-point PVA command, got {len(msg.points)} points")
    end = msg.points[1].time_from_start
    return PvaSegment(from_time(msg.header.stamp), (end.sec * NS_PER_S + end.nanosec) / NS_PER_S,
                      _pva(msg.points[0]), _pva(msg.points[1]))


# --- fine samples (sensor_msgs/PointCloud2 with FLOAT64 x, y, z, t) ----------------------------------


def _fine_fields() -> list[PointField]:
    return [PointField(name=n, offset=8 * i, datatype=PointField.FLOAT64, count=1) for i, n in enumerate(FINE_FIELDS)]


def fine_to_msg(stamp_ns: int, t_rel_s: np.ndarray, points_m: np.ndarray, frame_id: str = FRAME_ID) -> PointCloud2:
    """One point per fine time: x, y, z (m) and t (s relative to the stamp, in (−T, 0])."""
    n = len(t_rel_s)
    data = np.empty((n, 4))
    data[:, :3] = points_m
    data[:, 3] = t_rel_s
    msg = PointCloud2(height=1, width=n, fields=_fine_fields(), is_bigendian=False, point_step=FINE_POINT_STEP,
                      row_step=FINE_POINT_STEP * n, is_dense=True)
    msg.header.stamp = to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.data = array.array("B", data.tobytes())
    return msg


def msg_to_fine(msg: PointCloud2) -> tuple[np.ndarray, np.ndarray]:
    """(t_rel_s (n,), points_m (n, 3)) of a fine-sample cloud."""
    data = np.frombuffer(bytes(msg.data), dtype="<f8").reshape(-1, 4)
    return data[:, 3].copy(), data[:, :3].copy()


# --- frames (tf2_msgs/TFMessage) ------------------------------------------------------------------


def transforms_to_msg(stamp_ns: int, parents: tuple[str, ...], children: tuple[str, ...], translations_m: np.ndarray,
                      rotations_xyzw: np.ndarray, prefix: str = "") -> TFMessage:
    """One TransformStamped per child, all stamped `stamp_ns`: translation (m) and rotation (x, y, z, w); frame
    ids with `prefix` (contract.frame_prefix: the machine's namespace)."""
    stamp = to_time(stamp_ns)
    out = []
    for parent, child, t, q in zip(parents, children, translations_m.tolist(), rotations_xyzw.tolist()):
        tf = TransformStamped(child_frame_id=prefix + child)
        tf.header.stamp, tf.header.frame_id = stamp, prefix + parent
        tf.transform.translation.x, tf.transform.translation.y, tf.transform.translation.z = t
        tf.transform.rotation.x, tf.transform.rotation.y, tf.transform.rotation.z, tf.transform.rotation.w = q
        out.append(tf)
    return TFMessage(transforms=out)
