"""trajectory_node: streams the planned program as two-point PVA setpoints, running ahead of the clock.

At start it reads and plans the whole program once (its errors end the node with exit 2; the path for viewing);
then it reads and plans it again as the setpoints go out, holding only the sections around the clock (bounded
memory on a long program; the consumers give the first setpoint `startup_timeout_s`).

On /clock stamped t_c it publishes /trajectory/setpoint for every cycle up to t_c + (N − 1 + `lead_cycles`)·T,
N = `clock_every_cycles` (the sim runs N cycles before its next /clock; the path is known ahead, so the setpoint
never sits on the lockstep's critical path), /trajectory/status whenever the
program line, move, laser state or completion changes, and /trajectory/path once (latched) for viewing.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from hybridpos import contract
from hybridpos.config import PROGRAM_DIR
from hybridpos.lockstep import StampQueue
from hybridpos.nodebase import ContractNode, run_node
from hybridpos.rawio import PvaWriter, stamp_of
from hybridpos.rosio import to_time
from trajectory_node.gcode import INTERPRETERS, program_reader
from trajectory_node.planner import PathStatus, PathStream, plan_sections
from trajectory_node.section import path_points
from trajectory_node.stream import STATUS_NAME, setpoint_segment, status_report

PATH_SPACING_M = 1e-3


class TrajectoryNode(ContractNode):
    node_name = contract.TRAJECTORY

    def __init__(self, **node_options: Any) -> None:
        super().__init__(self.node_name, **node_options)
        program_file = self.declare("program_file", str(PROGRAM_DIR / "mousehole.ngc"), "G-code program to run")
        self.lead_cycles = self.declare("lead_cycles", 5, "setpoints published ahead of /clock", lo=1, hi=90)
        interpreter = self.declare("interpreter", "builtin", "G-code interpreter: builtin (our parser) or linuxcnc "
                                   "(LinuxCNC's rs274, fetched into the cache)", choices=INTERPRETERS)
        self._setpoint = self.contract_publisher(contract.SETPOINT)  # discovery goes on while the program is read
        self._status = self.contract_publisher(contract.STATUS)
        self._path_pub = self.contract_publisher(contract.PATH)
        self._setpoint_writer = PvaWriter(contract.AXES, self.frame_id)
        self.clock_every_cycles = self.config.timing.clock_every_cycles
        self._clock: StampQueue[None] = StampQueue(contract.CLOCK.name, self.period_ns * self.clock_every_cycles)
        self.next_k = 0
        self._last_status: PathStatus | None = None
        self.subscribe(contract.CLOCK, self._on_clock, raw=True)  # no callback runs before the constructor returns
        reader = program_reader(program_file, travel=self.config.travel,
                                kerf_widths_m=self.config.kerf.kerf_width_m, interpreter=interpreter)
        limits = self.config.path_limits
        points = path_points(plan_sections(reader, limits), PATH_SPACING_M)  # the first pass: errors, the path
        if reader.errors:
            raise reader.errors[0]
        self.program_name = reader.name
        self.path = PathStream(plan_sections(reader.reread(), limits))
        self._publish_path(points)

    def _publish_path(self, points: np.ndarray) -> None:
        msg = Path()
        msg.header.frame_id = self.frame_id
        for p in points:
            pose = PoseStamped()
            pose.header.frame_id = self.frame_id
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in p)
            pose.pose.orientation.w = 1.0
            msg.poses.append(pose)
        self._path_pub.publish(msg)

    def _on_clock(self, data: bytes) -> None:
        stamp_ns = stamp_of(data)
        k = contract.cycle_of(stamp_ns, self.period_ns)
        if k % self.clock_every_cycles == 0:  # the run's last clock may lie off that grid
            self._clock.put(stamp_ns, None)  # contiguity check
            self._clock.pop(stamp_ns)
        horizon = k + self.clock_every_cycles - 1 + self.lead_cycles
        if self.last_cycle is not None:
            horizon = min(horizon, self.last_cycle)
        while self.next_k <= horizon:
            self._publish_setpoint(self.next_k)
            self.next_k += 1

    def done(self) -> bool:
        return self.finished(self.next_k)

    def _publish_setpoint(self, k: int) -> None:
        segment = setpoint_segment(self.path, k, self.period_ns)
        self._setpoint.publish(self._setpoint_writer.message(segment))
        status = self.path.status_at(contract.ns_to_seconds(segment.t0_ns))
        if status != self._last_status:
            self._last_status = status
            self._publish_status(segment.t0_ns, status)

    def _publish_status(self, stamp_ns: int, status: PathStatus) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = to_time(stamp_ns)
        message, values = status_report(self.program_name, status)
        msg.status = [DiagnosticStatus(level=bytes([0]), name=STATUS_NAME, hardware_id=self.get_name(),
                                       message=message, values=[KeyValue(key=k, value=v) for k, v in values.items()])]
        self._status.publish(msg)


def main(args: list[str] | None = None) -> None:
    run_node(TrajectoryNode, args)


if __name__ == "__main__":
    main()
