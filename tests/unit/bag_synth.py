"""Synthetic contract messages for the bag tests: real message objects, serialized by rclpy.

Cycle k carries stamp t_k = k·T and values that are simple functions of k, so a test knows what a reader
must return. No rclpy.init is needed for serialization.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TransformStamped, Vector3Stamped
from nav_msgs.msg import Path
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2, PointField
from std_msgs.msg import Header, String
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from hybridpos import contract as c

PERIOD_NS = 1_000_000
FINE = 10  # fine samples per cycle
URDF = '<?xml version="1.0"?>\n<robot name="synth"><link name="machine"/></robot>\n'


_EXACT: dict[tuple[str, int], int] = {}


def serialize(msg: Any, type_name: str) -> bytes:
    """rclpy's serialization cut to the exact CDR length, as a live DDS sample arrives.

    rclpy.serialization.serialize_message returns rmw's *estimated* size, e.g. 12 bytes too many for a
    JointTrajectory; rosbags refuses such messages ("CDR message size mismatch"). The exact length comes
    from rosbags' own decoder, once per type and estimated length.
    """
    data = serialize_message(msg)
    key = (type_name, len(data))
    if key not in _EXACT:
        store = get_typestore(Stores.ROS2_JAZZY)
        msgdef = store.get_msgdef(type_name)
        _EXACT[key] = 4 + msgdef.deserialize_cdr_le(data[4:], 0, msgdef.cls, store)[1]
    return data[: _EXACT[key]]


def stamp(t_ns: int) -> Time:
    sec, nanosec = c.split_stamp(t_ns)
    return Time(sec=sec, nanosec=nanosec)


def header(t_ns: int) -> Header:
    return Header(stamp=stamp(t_ns), frame_id=c.FRAME_ID)


def pva(k: int, scale: float) -> np.ndarray:
    """(2 points, 3 quantities p/v/a, 3 joints) values of cycle k."""
    return scale * (k + np.arange(18, dtype=float).reshape(2, 3, 3) / 100.0)


def trajectory(t_ns: int, joints: tuple[str, ...], values: np.ndarray) -> JointTrajectory:
    points = [
        JointTrajectoryPoint(positions=list(values[i, 0]), velocities=list(values[i, 1]),
                             accelerations=list(values[i, 2]),
                             time_from_start=Duration(sec=0, nanosec=i * PERIOD_NS))
        for i in range(2)
    ]
    return JointTrajectory(header=header(t_ns), joint_names=list(joints), points=points)


def cloud(t_ns: int, points: np.ndarray, t_rel_s: np.ndarray) -> PointCloud2:
    data = np.column_stack([points, t_rel_s]).astype("<f8")
    fields = [PointField(name=n, offset=8 * i, datatype=PointField.FLOAT64, count=1) for i, n in enumerate("xyzt")]
    return PointCloud2(header=header(t_ns), height=1, width=len(data), fields=fields, is_bigendian=False,
                       point_step=32, row_step=32 * len(data), data=data.tobytes(), is_dense=True)


def fine(k: int, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Fine points (FINE, 3) and their times relative to t_k, in (−T, 0]."""
    t_rel = -(FINE - 1 - np.arange(FINE)) * PERIOD_NS / FINE / c.NS_PER_S
    pts = offset + k * 1e-3 + np.outer(np.arange(FINE), [1e-6, 2e-6, 3e-6])
    return pts, t_rel


def transforms(t_ns: int, k: int, children: tuple[str, ...]) -> TFMessage:
    """One transform per child, from `machine`, translated by k·(1, 2, 3) mm."""
    out = []
    for i, child in enumerate(children):
        tf = TransformStamped(header=header(t_ns), child_frame_id=child)
        tf.transform.translation.x, tf.transform.translation.y, tf.transform.translation.z = k * 1e-3, k * 2e-3, i
        tf.transform.rotation.w = 1.0
        out.append(tf)
    return TFMessage(transforms=out)


def cycles(n: int, *, first: int = 0) -> list[tuple[str, bytes]]:
    """(topic, serialized message) for cycles k = first .. first+n−1: one message per per-cycle topic,
    a path, the robot description and the static transforms first, the views (/tf, /joint_states) at the
    view cycles (the last one included) and a diagnostic every 100 cycles."""
    out: list[tuple[str, bytes]] = []

    def add(topic: c.Topic, msg: Any) -> None:
        out.append((topic.name, serialize(msg, topic.type_name)))

    add(c.ROBOT_DESCRIPTION, String(data=URDF))
    add(c.TF_STATIC, transforms(0, 0, ("head", "tcp")))

    add(c.PATH, Path(header=header(first * PERIOD_NS),
                     poses=[pose(i) for i in range(3)]))
    add(c.STATUS, DiagnosticArray(header=header(first * PERIOD_NS), status=[DiagnosticStatus(
        name="program", hardware_id=c.TRAJECTORY, values=[KeyValue(key="laser_on", value="false")])]))
    for k in range(first, first + n):
        t = k * PERIOD_NS
        add(c.CLOCK, Clock(clock=stamp(t)))
        add(c.LINEAR_SCALE, JointState(header=header(t), name=list(c.AXES), position=[k * 1.0, k * 2.0, k * 3.0],
                                       velocity=[-k * 1.0, -k * 2.0, -k * 3.0]))
        imu = Imu(header=header(t))
        imu.orientation_covariance[0] = -1.0
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = k * 0.5, -k * 0.5, 9.81
        add(c.ACCELEROMETER, imu)
        add(c.DRIVE_CURRENT, JointState(header=header(t), name=list(c.AXES), effort=[k + 0.1, k + 0.2, k + 0.3]))
        add(c.TCP_TRUE, cloud(t, *fine(k, 0.0)))
        add(c.SETPOINT, trajectory(t, c.AXES, pva(k, 1.0)))
        add(c.MACHINE_COMMAND, trajectory(t, c.AXES, pva(k, 2.0)))
        add(c.SCANNER_COMMAND, trajectory(t, c.SCANNER_JOINTS, pva(k, 1e-3)))
        add(c.SCANNER_STATE, vector(t, k * 1e-4))
        add(c.TCP_ACTUAL, cloud(t, *fine(k, 0.5)))
        add(c.TCP_ERROR, vector(t, k * 1e-6))
        if c.is_view_cycle(k, first + n - 1):
            add(c.TF, transforms(t, k, ("bridge", "y_slide")))
            add(c.JOINT_STATES, JointState(header=header(t), name=list(c.AXES), position=[k * 1e-3, 0.0, 0.0],
                                           velocity=[0.0, 0.0, 0.0]))
        if k % 100 == 0:
            status = DiagnosticStatus(level=DiagnosticStatus.WARN, name="lockstep", message=f"cycle {k}",
                                      hardware_id=c.SIM, values=[KeyValue(key="k", value=str(k))])
            add(c.DIAGNOSTICS, DiagnosticArray(header=header(t), status=[status]))
    return out


def pose(i: int) -> PoseStamped:
    p = PoseStamped(header=header(0))
    p.pose.position.x, p.pose.position.y = 0.1 * i, -0.1 * i
    return p


def vector(t_ns: int, base: float) -> Vector3Stamped:
    v = Vector3Stamped(header=header(t_ns))
    v.vector.x, v.vector.y, v.vector.z = base, 2 * base, 3 * base
    return v
