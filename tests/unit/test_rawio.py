"""The nodes' per-cycle messages as bytes (hybridpos.rawio): what the writers give is what rmw serializes for the
messages hybridpos.rosio builds (compared after rosbags' canonical round trip, as test_bagexport_cdr does:
rmw leaves alignment padding unset), and the readers give back the values of any message of the type, in the
contract's joint order, whatever layout the publisher chose."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2, PointField

from hybridpos import contract as c
from hybridpos import rawio
from hybridpos.pva import Pva, PvaSegment
from hybridpos.rosio import fine_to_msg, pva_to_msg, to_time
from tests.unit.bag_synth import serialize
from tests.unit.test_bagexport_cdr import canonical

RNG = np.random.default_rng(11)
STAMP_NS = 61_999_000_000


def _same(data: bytes, msg: object, topic: c.Topic) -> None:
    exact = serialize(msg, topic.type_name)
    assert data == canonical(exact, topic.type_name)
    assert len(data) == len(exact)


def _segment(duration_s: float = 1e-3) -> PvaSegment:
    values = RNG.normal(size=(6, 3))
    return PvaSegment(STAMP_NS, duration_s, Pva(*values[:3]), Pva(*values[3:]))


@pytest.mark.parametrize("joints, topic", [(c.AXES, c.MACHINE_COMMAND), (c.SCANNER_JOINTS, c.SCANNER_COMMAND)])
def test_pva_commands_equal_rmw_and_read_back(joints: tuple[str, ...], topic: c.Topic) -> None:
    segment = _segment()
    data = rawio.PvaWriter(joints).message(segment)
    _same(data, pva_to_msg(segment, joints), topic)
    back = rawio.PvaReader(joints).read(serialize_message(pva_to_msg(segment, joints)))  # rmw's own bytes
    assert back.t0_ns == segment.t0_ns and back.duration_s == segment.duration_s
    for a, b in ((back.start, segment.start), (back.end, segment.end)):
        for q in "pva":
            np.testing.assert_array_equal(getattr(a, q), getattr(b, q))


def test_a_command_in_another_joint_order_or_layout_reads_in_contract_order() -> None:
    reader = rawio.PvaReader(c.AXES)
    segment = _segment()
    reader.read(rawio.PvaWriter(c.AXES).message(segment))  # the layout the reader first learns
    msg = pva_to_msg(segment, c.AXES)
    msg.joint_names = ["z", "x", "y"]
    for point in msg.points:
        for field in ("positions", "velocities", "accelerations"):
            values = list(getattr(point, field))
            setattr(point, field, [values[2], values[0], values[1]])
    msg.header.frame_id = "world"  # another frame: another length, walked again
    back = reader.read(serialize_message(msg))
    np.testing.assert_array_equal(back.end.v, segment.end.v)
    with pytest.raises(ValueError, match="joint names"):
        rawio.PvaReader(c.SCANNER_JOINTS).read(serialize_message(msg))


def test_a_command_without_two_points_is_refused() -> None:
    msg = pva_to_msg(_segment(), c.AXES)
    msg.points = msg.points[:1]
    with pytest.raises(ValueError, match="1 points"):
        rawio.PvaReader(c.AXES).read(serialize_message(msg))


def test_sensor_messages_equal_rmw_and_read_back() -> None:
    position, velocity, effort, acc = RNG.normal(size=(4, 3))
    scale = JointState(name=list(c.AXES), position=position.tolist(), velocity=velocity.tolist())
    scale.header.stamp, scale.header.frame_id = to_time(STAMP_NS), c.FRAME_ID
    data = rawio.JointStateWriter(c.AXES, ("position", "velocity")).message(STAMP_NS, position=position,
                                                                            velocity=velocity)
    _same(data, scale, c.LINEAR_SCALE)
    stamp, values = rawio.JointStateReader(c.AXES).read(data)
    assert stamp == STAMP_NS and np.isnan(values["effort"]).all()
    np.testing.assert_array_equal(values["velocity"], velocity)

    imu = Imu()
    imu.header = scale.header
    imu.orientation_covariance[0] = -1.0
    imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = acc.tolist()
    data = rawio.ImuWriter().message(STAMP_NS, acc)
    _same(data, imu, c.ACCELEROMETER)
    stamp, back = rawio.ImuReader().read(serialize_message(imu))
    assert stamp == STAMP_NS
    np.testing.assert_array_equal(back, acc)

    vector = Vector3Stamped()
    vector.header = scale.header
    vector.vector.x, vector.vector.y, vector.vector.z = effort.tolist()
    _same(rawio.Vector3Writer().message(STAMP_NS, effort), vector, c.TCP_ERROR)
    _same(rawio.ClockWriter().message(STAMP_NS), Clock(clock=to_time(STAMP_NS)), c.CLOCK)
    assert rawio.stamp_of(rawio.ClockWriter().message(STAMP_NS)) == STAMP_NS


def test_fine_clouds_equal_rmw_and_read_back_from_any_field_layout() -> None:
    t_rel = -(9 - np.arange(10)) * 1e-4
    points = RNG.normal(size=(10, 3))
    data = rawio.FineWriter().message(STAMP_NS, t_rel, points)
    _same(data, fine_to_msg(STAMP_NS, t_rel, points), c.TCP_TRUE)
    reader = rawio.FineReader()
    stamp, t_back, p_back = reader.read(data)
    assert stamp == STAMP_NS
    np.testing.assert_array_equal(t_back, t_rel)
    np.testing.assert_array_equal(p_back, points)

    block = np.zeros((10, 5))  # another publisher: t first, x y z after, a padding field
    block[:, 0], block[:, 1:4] = t_rel, points
    fields = [PointField(name=n, offset=8 * i, datatype=PointField.FLOAT64, count=1)
              for i, n in enumerate(("t", "x", "y", "z", "pad"))]
    cloud = PointCloud2(height=1, width=10, fields=fields, point_step=40, row_step=400, is_dense=True,
                        data=block.tobytes())
    cloud.header.stamp = to_time(STAMP_NS)
    _, t_back, p_back = reader.read(serialize_message(cloud))
    np.testing.assert_array_equal(t_back, t_rel)
    np.testing.assert_array_equal(p_back, points)
