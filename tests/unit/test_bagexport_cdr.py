"""Hand CDR (hybridpos.cdrwrite) equals what rmw serializes for the messages the nodes build.

rmw leaves alignment padding unset, so both sides are compared after a canonical round trip through
rosbags (which writes zero padding); the hand bytes must already be canonical and as long as the exact
rmw message.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Path
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String

from hybridpos import cdrwrite
from hybridpos import contract as c
from hybridpos.pva import Pva, PvaSegment
from hybridpos.rosio import fine_to_msg, pva_to_msg, to_time, transforms_to_msg
from tests.unit.bag_synth import serialize

STORE = get_typestore(Stores.ROS2_JAZZY)
RNG = np.random.default_rng(7)
STAMPS = np.array([0, 1_000_000, 2_345_000_000, 61_999_000_000], dtype=np.int64)


def canonical(data: bytes, type_name: str) -> bytes:
    return STORE.serialize_cdr(STORE.deserialize_cdr(data, type_name), type_name)


def assert_same(rows: np.ndarray, messages: list[Any], topic: c.Topic) -> None:
    assert rows.shape[0] == len(messages)
    for row, msg in zip(rows, messages):
        exact = serialize(msg, topic.type_name)
        assert row.tobytes() == canonical(exact, topic.type_name)
        assert len(row) == len(exact)


def test_joint_trajectory_rows_equal_rmw_for_pva_commands() -> None:
    values = RNG.normal(size=(len(STAMPS), 6, 3))
    segments = [PvaSegment(int(t), 1e-3, Pva(*v[:3]), Pva(*v[3:])) for t, v in zip(STAMPS, values)]
    rows = cdrwrite.joint_trajectory_rows(STAMPS, c.SCANNER_JOINTS, 1_000_000, tuple(values[:, i] for i in range(3)),
                                          tuple(values[:, i] for i in range(3, 6)))
    assert_same(rows, [pva_to_msg(s, c.SCANNER_JOINTS) for s in segments], c.SCANNER_COMMAND)


def test_fine_cloud_rows_equal_rmw_for_fine_samples() -> None:
    t_rel = -(9 - np.arange(10)) * 1e-4
    points = RNG.normal(size=(len(STAMPS) * 10, 3))
    rows = cdrwrite.fine_cloud_rows(STAMPS, t_rel, points)
    assert_same(rows, [fine_to_msg(int(t), t_rel, points[10 * i: 10 * i + 10]) for i, t in enumerate(STAMPS)],
                c.TCP_TRUE)


def _joint_state(t_ns: int, **fields: np.ndarray) -> JointState:
    msg = JointState(name=list(c.AXES), **{k: v.tolist() for k, v in fields.items()})
    msg.header.stamp, msg.header.frame_id = to_time(t_ns), c.FRAME_ID
    return msg


def test_joint_state_rows_equal_rmw_with_and_without_empty_fields() -> None:
    pos, vel, eff = RNG.normal(size=(3, len(STAMPS), 3))
    assert_same(cdrwrite.joint_state_rows(STAMPS, c.AXES, position=pos, velocity=vel),
                [_joint_state(int(t), position=p, velocity=v) for t, p, v in zip(STAMPS, pos, vel)], c.LINEAR_SCALE)
    assert_same(cdrwrite.joint_state_rows(STAMPS, c.AXES, effort=eff),
                [_joint_state(int(t), effort=e) for t, e in zip(STAMPS, eff)], c.DRIVE_CURRENT)


def test_imu_vector_and_clock_rows_equal_rmw() -> None:
    acc = RNG.normal(size=(len(STAMPS), 3))
    imus, vectors = [], []
    for t, a in zip(STAMPS, acc):
        imu = Imu()
        imu.header.stamp, imu.header.frame_id = to_time(int(t)), c.FRAME_ID
        imu.orientation_covariance[0] = -1.0
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = (float(v) for v in a)
        imus.append(imu)
        vec = Vector3Stamped()
        vec.header = imu.header
        vec.vector.x, vec.vector.y, vec.vector.z = (float(v) for v in a)
        vectors.append(vec)
    assert_same(cdrwrite.imu_rows(STAMPS, acc), imus, c.ACCELEROMETER)
    assert_same(cdrwrite.vector3_stamped_rows(STAMPS, acc), vectors, c.TCP_ERROR)
    assert_same(cdrwrite.clock_rows(STAMPS), [Clock(clock=to_time(int(t))) for t in STAMPS], c.CLOCK)


def test_diagnostic_array_and_path_equal_rmw() -> None:
    values = {"program": "/p/corner.ngc", "line": "7", "laser_on": "true"}
    msg = DiagnosticArray(status=[DiagnosticStatus(level=bytes([1]), name="trajectory_node: status", message="x",
                                                   hardware_id=c.TRAJECTORY,
                                                   values=[KeyValue(key=k, value=v) for k, v in values.items()])])
    msg.header.stamp = to_time(5_000_000)
    assert_same(np.frombuffer(cdrwrite.diagnostic_array(5_000_000, [(1, "trajectory_node: status", "x",
                                                                     c.TRAJECTORY, values)]), np.uint8)[None],
                [msg], c.STATUS)
    points = RNG.normal(size=(5, 3))
    path = Path()
    path.header.frame_id = c.FRAME_ID
    for p in points:
        pose = PoseStamped()
        pose.header.frame_id = c.FRAME_ID
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in p)
        pose.pose.orientation.w = 1.0
        path.poses.append(pose)
    assert_same(np.frombuffer(cdrwrite.path(points), np.uint8)[None], [path], c.PATH)


def test_transform_rows_and_the_robot_description_equal_rmw() -> None:
    parents, children = ("machine", "bridge", "bridge_bend"), ("bridge", "bridge_bend", "y_slide")
    translations = RNG.normal(size=(len(STAMPS), 3, 3))
    rotations = RNG.normal(size=(len(STAMPS), 3, 4))
    rows = cdrwrite.transform_rows(STAMPS, parents, children, translations, rotations)
    assert_same(rows, [transforms_to_msg(int(t), parents, children, translations[i], rotations[i])
                       for i, t in enumerate(STAMPS)], c.TF)
    urdf = '<?xml version="1.0"?>\n<robot name="gantry"/>\n'
    assert_same(np.frombuffer(cdrwrite.string(urdf), np.uint8)[None], [String(data=urdf)], c.ROBOT_DESCRIPTION)


def test_rows_refuse_values_of_the_wrong_width() -> None:
    with pytest.raises(ValueError, match="slot vector holds 24 bytes"):
        cdrwrite.vector3_stamped_rows(STAMPS, np.zeros((len(STAMPS), 2)))
