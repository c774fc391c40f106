"""The in-process batch engine: the nodes' cores composed in one process, in the lockstep's cycle order.

Cycle k, exactly as in the ROS graph (DESIGN §3):
  1. plant output stamped t_k (sensors and tcp_true over (t_k−1, t_k]);
  2. setpoint for [t_k, t_k+1] from the planned path;
  3. strategy: axis and scanner commands for [t_k, t_k+1];
  4. scanner over (t_k−1, t_k] under the scanner command of cycle k−1;
  5. plant integrates [t_k, t_k+1] under the axis command of cycle k.
At the view cycles it samples the machine's frames for /tf and /joint_states, as sim_node does. Nothing in the
cycle reads the scanner, so step 4 runs for all cycles after the loop (scanner_node.scanner.Scanner.run, one
compiled call in ideal mode); where the scanner stops the run, the recording ends at that cycle as in the graph
(the compensator's statuses up to it, the scanner's in cycle order). The setpoints are sampled in one call
(trajectory_node.stream.setpoint_segments), with the numbers the node publishes.
Same cores and the same float operations as the nodes, so both engines give the same numbers, and each core
gets the configuration its node gets (hybridpos.config.node_config): the plant and the scanner all of it, the
planner and the strategy the controller's view, without the scenario's variations and faults. Each core's
/diagnostics statuses go through a StatusLog as in its node (hybridpos.diagnostics): the same statuses, stamps and
rate limit. A core that stops the run (a stuck scanner axis, a command the plant refuses) ends it as its node ends
the graph: the recording keeps every completed cycle, the outcome is `failed` and `StoppedRun` carries both.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from compensator_node.registry import make_strategy, models_metadata, retune
from compensator_node.reports import cycle_reports
from compensator_node.strategy import (
    PARAMETERS_MESSAGE,
    PARAMETERS_STATUS,
    SensorFrame,
    Strategy,
    StrategySettings,
    live_values,
    settings_metadata,
)
from hybridpos import contract
from hybridpos.bagwriter import END_STAMP_KEY
from hybridpos.config import MachineConfig, node_config
from hybridpos.diagnostics import ERROR, OK, RUN_END, StatusLog
from hybridpos.errors import HybridposError, RunFailed
from hybridpos.outcome import OUTCOME_KEY, OUTCOME_MESSAGE_KEY, run_outcome
from hybridpos.pva import PvaSegment
from hybridpos.recording import Diagnostic, FineSeries, FrameSeries, PvaSeries, Recording, VectorSeries
from scanner_node.scanner import Scanner
from sim_node.frames import FRAME_NAMES, FRAME_PARENTS, FrameSample, MachineFrames
from sim_node.mjcf import GantryModel
from sim_node.plant import Plant, PlantOutput
from sim_node.urdf import build_urdf
from trajectory_node.gcode import Program, load_program
from trajectory_node.planner import plan_path
from trajectory_node.stream import setpoint_segments


@dataclass(frozen=True)
class Result:
    recording: Recording
    wall_time_s: float
    cycles: int
    simulated_time_s: float
    cpu_time_s: float = 0.0  # CPU time of this process over the same span as wall_time_s

    @property
    def realtime_factor(self) -> float:
        return self.simulated_time_s / self.wall_time_s


class StoppedRun(RunFailed):
    """A run that a core ended with a controlled stop (exit 1); `result` holds the cycles up to the stop."""

    def __init__(self, message: str, result: Result) -> None:
        super().__init__(message)
        self.result = result


def last_cycle(duration_s: float, config: MachineConfig) -> int:
    """Index of the run's last cycle: program end (the planned duration) plus `settle_time_s`, rounded up to the
    control grid."""
    t = config.timing
    return math.ceil(round((duration_s + t.settle_time_s) / t.control_period_s, 9))


def _frame_series(config: MachineConfig, frames: MachineFrames, views: list[tuple[int, FrameSample]]) -> FrameSeries:
    samples = [v for _, v in views]

    def stacked(field: str) -> np.ndarray:
        return np.stack([getattr(v, field) for v in samples])

    return FrameSeries(build_urdf(config, dict(zip(FRAME_NAMES, frames.static))), FRAME_NAMES, FRAME_PARENTS,
                       frames.static, np.array([t for t, _ in views], dtype=np.int64), stacked("translations_m"),
                       stacked("rotations_xyzw"), stacked("joint_position_m"), stacked("joint_velocity_m_s"))


def _rows(vectors: list[np.ndarray]) -> np.ndarray:
    """Per-cycle 3-vectors stacked, (K, 3) (also for K = 0)."""
    return np.array(vectors, dtype=float).reshape(len(vectors), 3)


def _merged(statuses: list[Diagnostic], marks: list[int], scanner: list[tuple[int, Diagnostic]]) -> list[Diagnostic]:
    """The compensator's statuses with the scanner's of each cycle k after those of cycle k (as in the loop of
    the graph: compensator, then scanner, cycle by cycle)."""
    out, done = [], 0
    for k, status in scanner:
        out += statuses[done:marks[k]]
        done = max(done, marks[k])
        out.append(status)
    return out + statuses[done:]


def _pva_series(segments: list[PvaSegment]) -> PvaSeries:
    """Per-cycle commands as one series, each stamped its t0_ns."""
    return PvaSeries(np.array([seg.t0_ns for seg in segments], dtype=np.int64),
                     *(_rows([getattr(getattr(seg, end), q) for seg in segments]) for end in ("start", "end")
                       for q in "pva"))


class PlantLike(Protocol):
    """What the loop needs of sim_node.plant.Plant (hybridpos.study.shared_plant replays a recorded one): its
    outputs, and its MuJoCo model and state for the robot frames (`gantry`)."""

    gantry: GantryModel

    def initial_output(self) -> PlantOutput: ...

    def step(self, command: PvaSegment) -> PlantOutput: ...


def run(program: Program | str | Path, settings: StrategySettings, config: MachineConfig, *,
        interpreter: str = "builtin", plant: PlantLike | None = None, strategy: Strategy | None = None,
        changes: Mapping[int, StrategySettings] | None = None) -> Result:
    """Run `program` under `settings` on the plant of `config`; the Recording holds every signal. A program file
    is read by `interpreter` (a Program given is recorded as read by it, so scoring rebuilds the same geometry).
    `plant` and `strategy` stand in for the ones `config` and `settings` would build (a study reuses them).
    `changes` maps a cycle k to the settings from k on (live settings changed mid-run, as compensator_node
    applies a parameter set, with the same status: compensator_node.registry.retune).
    Raises StoppedRun (with the recording up to the stop) when a core ends the run."""
    planner = node_config(config, contract.TRAJECTORY)
    if not isinstance(program, Program):
        program = load_program(program, travel=planner.travel, kerf_widths_m=planner.kerf.kerf_width_m,
                               interpreter=interpreter)
    path = plan_path(program, planner.path_limits)
    period_ns, period_s = config.timing.control_period_ns, config.timing.control_period_s
    n = last_cycle(path.duration_s, config) + 1
    started, started_cpu = time.perf_counter(), time.process_time()
    plant, scanner = Plant(config) if plant is None else plant, Scanner(config)
    frames, views = MachineFrames(plant.gantry), []
    controller = node_config(config, contract.COMPENSATOR)
    strategy = make_strategy(settings, controller) if strategy is None else strategy
    status_logs = {node: StatusLog(node, period_ns) for node in contract.NODES}
    statuses: list[Diagnostic] = []
    samples, setpoints = setpoint_segments(path, n, period_ns)
    commands: list[tuple[PvaSegment, PvaSegment]] = []  # (axes, scanner) of every cycle the plant got
    outputs: list[PlantOutput] = []  # the plant output stamped t_k of those cycles
    marks: list[int] = []  # len(statuses) after each cycle's compensator statuses
    out = plant.initial_output()
    stop: tuple[str, int, HybridposError] | None = None  # (node, stamp, error) of a controlled stop
    for k, setpoint in enumerate(setpoints):
        t_ns = setpoint.t0_ns
        frame = SensorFrame(t_ns, out.scale_position_m, out.scale_velocity_m_s, out.specific_force_m_s2,
                            out.drive_current_a)
        try:
            if changes and k in changes:
                strategy = retune(strategy, changes[k], controller)
                statuses.append(status_logs[contract.COMPENSATOR].report(
                    t_ns, OK, PARAMETERS_STATUS, PARAMETERS_MESSAGE, live_values(changes[k]), force=True))
            axes, scan = strategy.step(setpoint, frame)
            statuses += cycle_reports(strategy, t_ns, status_logs[contract.COMPENSATOR])
        except HybridposError as exc:
            stop = (contract.COMPENSATOR, t_ns, exc)
            break
        marks.append(len(statuses))
        commands.append((axes, scan))
        outputs.append(out)
        if contract.is_view_cycle(k, n - 1):
            views.append((t_ns, frames.sample()))
        if k < n - 1:
            try:
                out = plant.step(axes)
            except HybridposError as exc:
                stop = (contract.SIM, t_ns, exc)
                break
    # the scanner after the loop (nothing in it reads the scanner), cycle k under the command of cycle k − 1;
    # where it stops the run, the run ends at that cycle as in the graph
    scanned = scanner.run([None, *(c[1] for c in commands[:-1])], [o.tcp_time_s for o in outputs],
                          [o.tcp_true_m for o in outputs], [s.t0_ns for s in setpoints[:len(outputs)]],
                          status_logs[contract.SCANNER])
    cycles = len(outputs)  # cycles recorded completely
    if scanned.stop is not None:
        cycles = scanned.stop[0]
        stop = (contract.SCANNER, setpoints[cycles].t0_ns, scanned.stop[1])
        commands, outputs, views = commands[:cycles], outputs[:cycles], [v for v in views if v[0] < stop[1]]
    statuses = _merged(statuses[:marks[cycles] if cycles < len(marks) else len(statuses)], marks, scanned.statuses)
    if stop is None:
        statuses.append(status_logs[contract.SIM].report(contract.stamp_ns(n - 1, period_ns), OK, *RUN_END,
                                                         force=True))
    else:
        statuses.append(status_logs[stop[0]].report(stop[1], ERROR, "error", str(stop[2]), force=True))
    wall, cpu = time.perf_counter() - started, time.process_time() - started_cpu
    outcome, why = run_outcome(statuses, stop is None)
    stamps = np.arange(cycles, dtype=np.int64) * period_ns
    empty = np.zeros((0, 3))

    def vec(field: str) -> VectorSeries:
        return VectorSeries(stamps, _rows([getattr(o, field) for o in outputs]))

    def fine(points: list[np.ndarray]) -> np.ndarray:
        return np.concatenate(points) if points else empty

    fine_s = [o.tcp_time_s for o in outputs]
    times = (np.repeat(stamps, [len(t) for t in fine_s]) + np.round(fine(fine_s) * contract.NS_PER_S).astype(np.int64)
             if fine_s else np.zeros(0, dtype=np.int64))
    setpoint = PvaSeries(stamps, *(np.ascontiguousarray(samples[j:cycles + j, i]) for j in (0, 1) for i in range(3)))
    ends_at_t_k = np.cumsum([len(t) for t in fine_s]) - 1  # the last fine sample of each cycle is at t_k
    tcp_error = scanned.tcp_actual_m[ends_at_t_k].reshape(cycles, 3) - setpoint.p0
    recording = Recording(
        config_yaml=config.to_yaml(), program_name=Path(program.name).name, program_text=program.text,
        metadata={"engine": "batch", **settings_metadata(settings), **models_metadata(settings, controller),
                  "contract_version": str(contract.CONTRACT_VERSION), "interpreter": interpreter,
                  END_STAMP_KEY: str(contract.stamp_ns(n - 1, period_ns)), OUTCOME_KEY: outcome,
                  **({OUTCOME_MESSAGE_KEY: why} if why else {})},
        control_period_ns=period_ns, setpoint=setpoint, machine_command=_pva_series([c[0] for c in commands]),
        scanner_command=_pva_series([c[1] for c in commands]), scale_position=vec("scale_position_m"),
        scale_velocity=vec("scale_velocity_m_s"), specific_force=vec("specific_force_m_s2"),
        drive_current=vec("drive_current_a"),
        tcp_true=FineSeries(times, fine([o.tcp_true_m for o in outputs])),
        tcp_actual=FineSeries(times, scanned.tcp_actual_m[:len(times)]),
        scanner_state=VectorSeries(stamps, scanned.state_m[:cycles]), tcp_error=VectorSeries(stamps, tcp_error),
        diagnostics=tuple(sorted(statuses, key=lambda d: d.stamp_ns)), frames=_frame_series(config, frames, views))
    result = Result(recording, wall, cycles, max(cycles - 1, 0) * period_s, cpu)
    if stop is not None:
        raise StoppedRun(f"{stop[0]}: {stop[2]}", result)
    return result
