"""The vectorised CDR decoder groups messages by byte layout and reads every group right."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from hybridpos import cdrread
from hybridpos import contract as c
from hybridpos.bagio import load_recording
from hybridpos.bagwriter import BagWriter
from hybridpos.errors import BagError
from tests.unit import bag_synth


def joint_state(k: int, names: list[str], position: list[float], velocity: list[float]) -> bytes:
    msg = JointState(header=bag_synth.header(k * bag_synth.PERIOD_NS), name=names, position=position,
                     velocity=velocity)
    return bag_synth.serialize(msg, c.LINEAR_SCALE.type_name)


def test_joint_states_with_other_name_orders_and_empty_fields_are_reordered_by_stamp() -> None:
    datas = [
        joint_state(2, ["x", "y", "z"], [2.0, 20.0, 200.0], [1.0, 2.0, 3.0]),
        joint_state(0, ["z", "x", "y"], [0.3, 0.1, 0.2], [3.0, 1.0, 2.0]),  # another order, same lengths
        joint_state(1, ["x", "y", "z"], [1.0, 10.0, 100.0], []),  # no velocity: another layout
        joint_state(3, ["x", "y", "z"], [3.0, 30.0, 300.0], [1.0, 2.0, 3.0]),
    ]
    groups = cdrread.decode_groups(datas, lambda cur: (cur.header(), cur.strings()))
    assert [g.index.tolist() for g in groups] == [[0, 3], [1], [2]]
    out = cdrread.joint_state(datas, c.AXES)
    np.testing.assert_array_equal(out["stamps_ns"], np.arange(4) * bag_synth.PERIOD_NS)
    np.testing.assert_array_equal(out["position"], [[0.1, 0.2, 0.3], [1, 10, 100], [2, 20, 200], [3, 30, 300]])
    np.testing.assert_array_equal(out["velocity"][[0, 2, 3]], [[1, 2, 3]] * 3)
    assert np.isnan(out["velocity"][1]).all() and np.isnan(out["effort"]).all()


def test_point_clouds_of_different_sizes_keep_every_sample_in_time_order() -> None:
    clouds = []
    for k, n in ((1, 10), (0, 1), (2, 3)):
        t_rel = -np.arange(n)[::-1] * 1e-4
        pts = np.column_stack([np.full(n, k), np.arange(n), -np.arange(n)]).astype(float)
        clouds.append(bag_synth.serialize(bag_synth.cloud(k * bag_synth.PERIOD_NS, pts, t_rel), c.TCP_TRUE.type_name))
    out = cdrread.point_cloud_xyzt(clouds)
    assert out["times_ns"].shape == (14,) and out["points_m"].shape == (14, 3)
    np.testing.assert_array_equal(out["points_m"][:, 0], [0] + [1] * 10 + [2] * 3)
    np.testing.assert_array_equal(out["times_ns"][:3], [0, 1_000_000 - 900_000, 1_000_000 - 800_000])
    assert np.all(np.diff(out["times_ns"]) > 0)


def test_a_command_with_one_point_is_refused_naming_the_topic(tmp_path: Path) -> None:
    path = tmp_path / "one_point.mcap"
    bad = bag_synth.trajectory(0, c.AXES, bag_synth.pva(0, 1.0))
    bad.points = bad.points[:1]
    with BagWriter(path, metadata={"control_period_ns": str(bag_synth.PERIOD_NS)}) as bag:
        bag.write(c.SETPOINT.name, bag_synth.serialize(bad, c.SETPOINT.type_name), 0)
    with pytest.raises(BagError, match=r"topic /trajectory/setpoint: a command has 1 points, the contract needs 2"):
        load_recording(path)


def test_two_thousand_cycles_load_completely(tmp_path: Path) -> None:
    """(How fast: `hybridpos bench graph`, bag load per cycle, a bound row.)"""
    path = tmp_path / "long.mcap"
    with BagWriter(path, attachments={"config": "timing:\n  control_period_s: 0.001\n"}) as bag:
        for topic, data in bag_synth.cycles(2000):
            bag.write(topic, data, 0)
    rec = load_recording(path)
    assert rec.tcp_actual.times_ns.shape == (2000 * bag_synth.FINE,) and rec.machine_command.p0.shape == (2000, 3)
    np.testing.assert_array_equal(rec.setpoint.stamps_ns, np.arange(2000) * bag_synth.PERIOD_NS)
    np.testing.assert_array_equal(rec.scale_position.values[-1], [1999.0, 3998.0, 5997.0])
