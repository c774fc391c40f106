"""trajectory_node in-process: setpoints exactly `lead_cycles` ahead of /clock and not past the last cycle, equal
to the planner's; a status whenever line, laser or completion changes; the path latched once."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from hybridpos import contract
from hybridpos.config import load_config
from hybridpos.engine import last_cycle
from hybridpos.programs import corner_gcode
from hybridpos.pva import PvaSegment
from hybridpos.rosio import from_time, msg_to_pva, qos_profile, to_time, topic_class
from tests.conftest import consumer_peers, spin_until
from trajectory_node.gcode import load_program
from trajectory_node.node import TrajectoryNode
from trajectory_node.planner import plan_path
from trajectory_node.stream import setpoint_segment, status_report

LEAD = 4
STEPPED = 12  # clocks sent one at a time (then the rest at once)


def test_setpoints_lead_the_clock_by_lead_cycles_and_statuses_follow_the_program(ros_context: object,
                                                                                  tmp_path: Path) -> None:
    program_file = tmp_path / "corner.ngc"
    program_file.write_text(corner_gcode(5.0, leg_mm=10.0))
    config = load_config()
    program = load_program(program_file, travel=config.travel)
    path = plan_path(program, config.path_limits)
    last, period_ns = last_cycle(path.duration_s, config), config.timing.control_period_ns
    node = TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter("program_file", value=str(program_file)), Parameter("lead_cycles", value=LEAD),
        Parameter("stop_time_s", value=last * config.timing.control_period_s)])
    peer = Node("peer", context=ros_context)
    clock = peer.create_publisher(topic_class(contract.CLOCK), contract.CLOCK.name, qos_profile(contract.CLOCK.qos))
    setpoints: dict[int, PvaSegment] = {}  # by stamp: each of the two consumers (compensator, scanner) gets one
    statuses, paths = [], []
    consumers = consumer_peers(ros_context, (contract.SETPOINT,),
                               lambda _, m: setpoints.setdefault(from_time(m.header.stamp), msg_to_pva(m)))
    for topic, out in ((contract.STATUS, statuses), (contract.PATH, paths)):
        peer.create_subscription(topic_class(topic), topic.name, out.append, qos_profile(topic.qos))
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (node, peer, *consumers):
        executor.add_node(n)
    spin_until(executor, lambda: clock.get_subscription_count() >= 1 and node.outputs_matched and paths)

    for k in range(STEPPED):  # after /clock t_k: setpoints through t_k+LEAD, none beyond
        clock.publish(Clock(clock=to_time(k * period_ns)))
        spin_until(executor, lambda k=k: len(setpoints) == k + LEAD + 1)
        assert node.next_k == k + LEAD + 1
    for k in range(STEPPED, last + 1):
        clock.publish(Clock(clock=to_time(k * period_ns)))
    spin_until(executor, lambda: len(setpoints) == last + 1 and node.next_k == last + 1)

    assert sorted(setpoints) == [k * period_ns for k in range(last + 1)]
    for k, got in enumerate(setpoints[t] for t in sorted(setpoints)):
        want = setpoint_segment(path, k, period_ns)
        assert got.t0_ns == want.t0_ns
        for end in ("start", "end"):
            for field in ("p", "v", "a"):
                np.testing.assert_array_equal(getattr(getattr(got, end), field), getattr(getattr(want, end), field))
    changes = []  # (stamp, message, values) at every change of the planner's status over the run's cycles
    for k in range(last + 1):
        status = path.status_at(k * config.timing.control_period_s)
        if not changes or changes[-1][3] != status:
            changes.append((k * period_ns, *status_report(program.name, status), status))
    spin_until(executor, lambda: len(statuses) >= len(changes))
    assert [(from_time(m.header.stamp), m.status[0].message, {v.key: v.value for v in m.status[0].values})
            for m in statuses] == [c[:3] for c in changes]
    assert [c[3].laser_on for c in changes].count(True) >= 1 and changes[-1][3].done  # the cut and its end
    assert len(paths) == 1 and len(paths[0].poses) > 10
    node.destroy_node()
    peer.destroy_node()


def _stamped_setpoints(ros_context: object, tmp_path: Path, *extra: Parameter):  # type: ignore[no-untyped-def]
    """trajectory_node on a corner program (no stop time) with LEAD and `extra`, a /clock publisher, and the
    stamps of the setpoints it sent, matched and ready to spin: (node, peer, clock, executor, stamps)."""
    program_file = tmp_path / "corner.ngc"
    program_file.write_text(corner_gcode(5.0, leg_mm=10.0))
    node = TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter("program_file", value=str(program_file)), Parameter("lead_cycles", value=LEAD), *extra])
    peer = Node("peer", context=ros_context)
    clock = peer.create_publisher(topic_class(contract.CLOCK), contract.CLOCK.name, qos_profile(contract.CLOCK.qos))
    stamps: set[int] = set()
    consumers = consumer_peers(ros_context, (contract.SETPOINT,), lambda _, m: stamps.add(from_time(m.header.stamp)))
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (node, peer, *consumers):
        executor.add_node(n)
    spin_until(executor, lambda: clock.get_subscription_count() >= 1 and node.outputs_matched)
    return node, peer, clock, executor, stamps


def test_without_a_stop_time_the_setpoints_keep_lead_cycles_ahead(ros_context: object, tmp_path: Path) -> None:
    """stop_time_s 0 (run until stopped): the same lead, with no last cycle to clip it."""
    node, peer, clock, executor, stamps = _stamped_setpoints(ros_context, tmp_path)
    period_ns = node.period_ns
    for k in range(STEPPED):
        clock.publish(Clock(clock=to_time(k * period_ns)))
        spin_until(executor, lambda k=k: len(stamps) == k + LEAD + 1)
        assert node.next_k == k + LEAD + 1
    assert sorted(stamps) == [k * period_ns for k in range(STEPPED + LEAD)]
    node.destroy_node()
    peer.destroy_node()


def test_with_a_clock_every_n_cycles_the_setpoints_cover_the_cycles_until_the_next_clock(ros_context: object,
                                                                                          tmp_path: Path) -> None:
    """timing.clock_every_cycles N: the sim runs N cycles between two /clock messages, so after /clock t_k the
    setpoints reach t_k+N-1+lead (with only lead_cycles the lockstep waited for a setpoint that was never sent)."""
    every = 10
    config = load_config()
    config_file = tmp_path / "config.yaml"
    config_file.write_text(config.model_copy(update={
        "timing": config.timing.model_copy(update={"clock_every_cycles": every})}).to_yaml())
    node, peer, clock, executor, stamps = _stamped_setpoints(ros_context, tmp_path,
                                                             Parameter("config_file", value=str(config_file)))
    period_ns = node.period_ns
    for k in (0, every, 2 * every):
        clock.publish(Clock(clock=to_time(k * period_ns)))
        spin_until(executor, lambda k=k: len(stamps) == k + every + LEAD)
        assert node.next_k == k + every + LEAD
    assert sorted(stamps) == [k * period_ns for k in range(3 * every + LEAD)]
    node.destroy_node()
    peer.destroy_node()
