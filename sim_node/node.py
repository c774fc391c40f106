"""sim_node: owns simulation time; publishes /clock and the sensor topics, integrates on /machine/command.

Lockstep cycle k (DESIGN §3): publish /clock and every sensor topic stamped t_k, wait for /machine/command
stamped t_k, integrate the plant to t_k+1, repeat. `realtime` mode paces itself to the wall clock: cycle k+1
goes out when it is due, with the command stamped t_k if it came in time, else holding the latest one (a
deadline miss); misses and the lag behind the wall clock (sim_node.realtime) go to /diagnostics, and a run
that fell behind by more than `max_lag_cycles` ends with an ERROR status saying so. For viewers it publishes
the machine itself: robot_description (the URDF, sim_node.urdf) and /tf_static once, /tf and /joint_states
every contract.VIEW_EVERY_CYCLES cycles (sim_node.frames: the MuJoCo poses, ground truth).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from rclpy.parameter import Parameter
from std_msgs.msg import String

from hybridpos import cdrwrite, contract
from hybridpos.diagnostics import OK, REALTIME, RUN_END
from hybridpos.errors import HybridposError
from hybridpos.lockstep import StampQueue
from hybridpos.nodebase import ContractNode, run_node
from hybridpos.pva import PvaSegment
from hybridpos.rawio import ClockWriter, FineWriter, ImuWriter, JointStateWriter, PvaReader, stamp_of
from hybridpos.rosio import transforms_to_msg
from sim_node.frames import FRAME_NAMES, MachineFrames
from sim_node.plant import Plant, PlantOutput
from sim_node.realtime import RealtimePacer
from sim_node.urdf import build_urdf

REALTIME_TICKS_PER_CYCLE = 2  # realtime mode checks for due cycles this often per control period
REALTIME_STATUS_EVERY_CYCLES = 100  # a realtime run that misses deadlines says so this often (and at its end)


class SimNode(ContractNode):
    node_name = contract.SIM

    def __init__(self, **node_options: Any) -> None:
        super().__init__(self.node_name, **node_options)
        if self.get_parameter("use_sim_time").value:  # the launcher gives it to every node; this one makes /clock
            self.set_parameters([Parameter("use_sim_time", value=False)])
            self.get_logger().info("use_sim_time ignored: sim_node publishes /clock")
        timing = self.config.timing
        self.mode = self.declare("mode", timing.mode, "lockstep waits for every command; realtime paces "
                                 "to the wall clock", choices=("lockstep", "realtime"))
        self.plant = Plant(self.config)
        self.k = 0
        self._pub = {t.name: self.contract_publisher(t) for t in contract.topics_published_by(contract.SIM)
                     if t is not contract.DIAGNOSTICS}
        self._commands: StampQueue[PvaSegment] = StampQueue(contract.MACHINE_COMMAND.name, self.period_ns)
        self._latest: PvaSegment | None = None
        self.max_lag = self.declare("max_lag_cycles", timing.max_lag_cycles, "lockstep: cycle k+1 goes out only "
                                    "once /tcp/actual of cycle k+1-max_lag_cycles is in (bounds how far scanner_node "
                                    "may lag); realtime: the largest lag behind the wall clock of a run that kept up",
                                    lo=1, hi=50)
        self._tcp_actual: StampQueue[None] = StampQueue(contract.TCP_ACTUAL.name, self.period_ns)
        self._clock_writer = ClockWriter()
        self._fine_writer, self._imu_writer = FineWriter(self.frame_id), ImuWriter(self.frame_id)
        self._position_velocity_writer = JointStateWriter(contract.AXES, ("position", "velocity"), self.frame_id)
        self._current_writer = JointStateWriter(contract.AXES, ("effort",), self.frame_id)
        self._command_reader = PvaReader(contract.AXES)
        self.subscribe(contract.MACHINE_COMMAND, self._on_command, raw=True)
        self.subscribe(contract.TCP_ACTUAL, self._on_tcp_actual, raw=True)
        self._frames = MachineFrames(self.plant.gantry)
        self._publish_model()
        self._publish_cycle(self.plant.initial_output())
        self.pacer = RealtimePacer(self.period_s, self.max_lag)
        if self.mode == "realtime":
            self.timer_driven = True
            self.steady_timer(self.period_s / REALTIME_TICKS_PER_CYCLE, self._advance_realtime)

    def _publish_model(self) -> None:
        """robot_description and /tf_static (the static frames at the start), latched."""
        urdf = build_urdf(self.config, dict(zip(FRAME_NAMES, self._frames.static)))
        self._pub[contract.ROBOT_DESCRIPTION.name].publish(String(data=urdf))
        rest = self._frames.transforms(self._frames.sample(), static=True)
        self._pub[contract.TF_STATIC.name].publish(transforms_to_msg(0, *rest, prefix=self.frame_prefix))

    def _publish_view(self, stamp_ns: int) -> None:
        """/tf of the moving frames and /joint_states of the drives at t_k."""
        now = self._frames.sample()
        parents, children, translations_m, rotations_xyzw = self._frames.transforms(now, static=False)
        tf = cdrwrite.transform_rows(np.array([stamp_ns]), [self.frame_prefix + p for p in parents],
                                     [self.frame_prefix + c for c in children], translations_m[None],
                                     rotations_xyzw[None])
        self._pub[contract.TF.name].publish(tf[0].tobytes())
        self._pub[contract.JOINT_STATES.name].publish(self._position_velocity_writer.message(
            stamp_ns, position=now.joint_position_m, velocity=now.joint_velocity_m_s))

    def _publish_cycle(self, out: PlantOutput) -> None:
        stamp_ns = contract.stamp_ns(self.k, self.period_ns)
        # the compensator's inputs first: only they are on the lockstep's critical path (trajectory_node runs
        # lead_cycles ahead of /clock, scanner_node max_lag_cycles behind)
        self._pub[contract.LINEAR_SCALE.name].publish(self._position_velocity_writer.message(
            stamp_ns, position=out.scale_position_m, velocity=out.scale_velocity_m_s))
        self._pub[contract.ACCELEROMETER.name].publish(self._imu_writer.message(stamp_ns, out.specific_force_m_s2))
        self._pub[contract.DRIVE_CURRENT.name].publish(self._current_writer.message(
            stamp_ns, effort=out.drive_current_a))
        self._pub[contract.TCP_TRUE.name].publish(self._fine_writer.message(stamp_ns, out.tcp_time_s, out.tcp_true_m))
        if self.k % self.config.timing.clock_every_cycles == 0 or self.k == self.last_cycle:
            self._pub[contract.CLOCK.name].publish(self._clock_writer.message(stamp_ns))
        if contract.is_view_cycle(self.k, self.last_cycle):
            self._publish_view(stamp_ns)
        self.watchdog.progress(time.monotonic())
        if self.k == self.last_cycle:
            self.watchdog.pause()
            self.diagnose(stamp_ns, OK, *RUN_END, force=True)

    def _advance(self, command: PvaSegment) -> None:
        stamp_ns = contract.stamp_ns(self.k, self.period_ns)
        try:
            out = self.plant.step(command)
        except HybridposError as exc:
            self.fail(stamp_ns, exc)
        self.k += 1
        self._publish_cycle(out)

    def _on_command(self, data: bytes) -> None:
        command = self._command_reader.read(data)
        if not np.all(np.isfinite([command.start.p, command.end.p])):
            self.fail(command.t0_ns, HybridposError(
                f"non-finite value on {contract.MACHINE_COMMAND.name} stamped {command.t0_ns} ns: "
                f"{command.start.p.tolist()} -> {command.end.p.tolist()}; axes stopped"))
        if self.mode == "realtime":
            self._latest = command
            self._advance_realtime()
            return
        self._commands.put(command.t0_ns, command)
        self._advance_while_ready()

    def _on_tcp_actual(self, data: bytes) -> None:
        self._tcp_actual.put(stamp_of(data), None)  # contiguity check; only the stamp counts
        self._advance_while_ready()

    def _scanner_caught_up(self) -> bool:
        """The scanner has finished cycle k+1−max_lag (its /tcp/actual is in)."""
        return self._tcp_actual.next_stamp_ns > contract.stamp_ns(self.k + 1 - self.max_lag, self.period_ns)

    def _advance_while_ready(self) -> None:
        while (self.k != self.last_cycle and self._scanner_caught_up()
               and self._commands.has(contract.stamp_ns(self.k, self.period_ns))):
            self._advance(self._commands.pop(contract.stamp_ns(self.k, self.period_ns)))

    def _advance_realtime(self) -> None:
        """Every cycle that is due goes out (on the tick, or at once when its command comes in late)."""
        now = time.monotonic()
        if self.pacer.start_s is None:
            if self._latest is None:
                return
            self.pacer.start(now)  # the wall clock starts with the loop closed: the first command is in
        while self.k != self.last_cycle and self.pacer.due(self.k + 1, now):
            t0 = contract.stamp_ns(self.k, self.period_ns)
            latest = self._latest
            on_time = latest is not None and latest.t0_ns == t0
            if latest is None:
                command = PvaSegment.hold(t0, self.period_s, np.zeros(3))  # the machine starts at the origin
            elif on_time:
                command = latest
            else:  # the compensator is late: hold the end of its latest command
                command = PvaSegment(t0, self.period_s, latest.end, latest.end)
            self.pacer.record(self.k + 1, now, on_time)
            last = self.k + 1 == self.last_cycle
            if last or ((self.pacer.misses or self.pacer.fell_behind) and self.k % REALTIME_STATUS_EVERY_CYCLES == 0):
                level, message = self.pacer.verdict()  # the verdict before the last cycle's topics (they end
                self.diagnose(contract.stamp_ns(self.k + 1, self.period_ns), level, REALTIME, message,  # the bag)
                              self.pacer.summary(), force=last)
            self._advance(command)
            now = time.monotonic()

    def done(self) -> bool:
        return self.k == self.last_cycle

    def waiting_for(self) -> tuple[list[str], int]:
        if self.mode == "realtime" or self.k == self.last_cycle:
            return [], 0
        if not self._scanner_caught_up():
            return [contract.TCP_ACTUAL.name], self._tcp_actual.next_stamp_ns
        return [contract.MACHINE_COMMAND.name], contract.stamp_ns(self.k, self.period_ns)


def main(args: list[str] | None = None) -> None:
    run_node(SimNode, args)


if __name__ == "__main__":
    main()
