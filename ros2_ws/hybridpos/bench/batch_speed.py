"""Batch engine benchmark (`hybridpos bench batch`, and part of `hybridpos bench graph`): real-time factor
without and with a bag, against the plant alone, and the cost of serializing a cycle's messages by hand
(hybridpos.cdrwrite) or with rclpy.

- batch: `engine.run` on the program (wall time of the cycle loop, as Result reports it);
- batch + bag: the same plus `bagexport.write_bag` to a temporary file (zstd chunks, attachments);
- plant alone: sim_node's Plant stepped with the run's own axis commands, nothing else;
- serialization: every per-cycle message of the run, as the nodes would publish it, either built with
  hybridpos.rosio and sim_node's message code and serialized by rclpy.serialization.serialize_message,
  or written by cdrwrite (vectorised per topic). Both in µs per cycle.
- bag load and scoring: `bagio.load_recording` of that bag and `scoring.score_recording` of the run, in µs
  per cycle.
Each figure is the best of `repeats` runs (the machine is shared; engine and plant runs alternate so that
both see the same load); the engine and the plant are timed in wall and in this process's CPU time (on a shared
machine the CPU time leaves out the waits for a core). `required` holds the bound rows (hybridpos.bench.bounds):
batch CPU per cycle ≤ 1.4 × plant alone's;
bag load and scoring ≤ 250 µs per cycle each (0.5 s for 2000 cycles, the budget the CI tier used to
time); cdrwrite ≥ 3x faster than rclpy's serialize_message.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from compensator_node.strategy import StrategySettings
from hybridpos import bagexport, bagio, contract, engine
from hybridpos.bench.bounds import judge
from hybridpos.config import PROGRAM_DIR, MachineConfig, load_config
from hybridpos.pva import Pva, PvaSegment
from hybridpos.recording import PvaSeries, Recording
from hybridpos.scoring import score_recording
from sim_node.plant import Plant
from trajectory_node.gcode import load_program
from trajectory_node.planner import plan_path

DEFAULT_PROGRAM = PROGRAM_DIR / "mousehole.ngc"


def _segments(series: PvaSeries, period_s: float) -> list[PvaSegment]:
    return [PvaSegment(int(series.stamps_ns[k]), period_s, Pva(series.p0[k], series.v0[k], series.a0[k]),
                       Pva(series.p1[k], series.v1[k], series.a1[k])) for k in range(len(series.stamps_ns))]


def plant_alone_s(recording: Recording, config: MachineConfig) -> tuple[float, float]:
    """Wall and CPU seconds to step a fresh Plant through the run's axis commands (all but the last cycle's)."""
    commands = _segments(recording.machine_command, config.timing.control_period_s)[:-1]
    plant = Plant(config)
    started, cpu = time.perf_counter(), time.process_time()
    for command in commands:
        plant.step(command)
    return time.perf_counter() - started, time.process_time() - cpu


def rclpy_serialize_s(recording: Recording, config: MachineConfig) -> float:
    """Wall seconds to build and serialize every per-cycle message of the run with rclpy."""
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState

    from hybridpos.rosio import fine_to_msg, pva_to_msg, to_time

    r, c, period_s = recording, contract, config.timing.control_period_s
    t_rel = bagexport.fine_times_s(config.timing)
    n = len(t_rel)
    setpoint, axes, scan = (_segments(s, period_s) for s in (r.setpoint, r.machine_command, r.scanner_command))
    started = time.perf_counter()
    for k, t_ns in enumerate(r.setpoint.stamps_ns.tolist()):
        stamp = to_time(t_ns)
        out = [Clock(clock=stamp)]
        scale = JointState(name=list(c.AXES), position=r.scale_position.values[k].tolist(),
                           velocity=r.scale_velocity.values[k].tolist())
        scale.header.stamp, scale.header.frame_id = stamp, c.FRAME_ID
        imu = Imu()
        imu.header = scale.header
        imu.orientation_covariance[0] = -1.0
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = (
            float(v) for v in r.specific_force.values[k])
        current = JointState(name=list(c.AXES), effort=r.drive_current.values[k].tolist())
        current.header = scale.header
        out += [scale, imu, current, fine_to_msg(t_ns, t_rel, r.tcp_true.points_m[k * n:(k + 1) * n]),
                pva_to_msg(setpoint[k], c.AXES), pva_to_msg(axes[k], c.AXES), pva_to_msg(scan[k], c.SCANNER_JOINTS),
                fine_to_msg(t_ns, t_rel, r.tcp_actual.points_m[k * n:(k + 1) * n])]
        for v in (r.scanner_state.values[k], r.tcp_error.values[k]):
            msg = Vector3Stamped()
            msg.header = scale.header
            msg.vector.x, msg.vector.y, msg.vector.z = (float(x) for x in v)
            out.append(msg)
        for msg in out:
            serialize_message(msg)
    return time.perf_counter() - started


def cdrwrite_serialize_s(recording: Recording, config: MachineConfig, program_file: Path) -> float:
    """Wall seconds for bagexport's messages of the run (cdrwrite), path and status included."""
    program = load_program(program_file, travel=config.travel)
    path = plan_path(program, config.path_limits)
    started = time.perf_counter()
    for _ in bagexport.bag_messages(recording, path, program.name, config.timing):
        pass
    return time.perf_counter() - started


def _best(repeats: int, measure: Any) -> float:
    return min(measure() for _ in range(repeats))


def _timed(call: Any) -> float:
    """Wall seconds of one call."""
    started = time.perf_counter()
    call()
    return time.perf_counter() - started


def bench_batch(program: Path = DEFAULT_PROGRAM, strategy: str = "frequency_split",
                config: MachineConfig | None = None, repeats: int = 3) -> dict[str, Any]:
    """Measured figures for the batch engine on `program` (see the module docstring)."""
    config = config or load_config()
    settings = StrategySettings(strategy)
    runs, plant_runs_s = [], []
    for _ in range(repeats):  # interleaved, so that both see the same load on a shared machine
        runs.append(engine.run(program, settings, config))
        plant_runs_s.append(plant_alone_s(runs[-1].recording, config))
    result = min(runs, key=lambda r: r.wall_time_s)
    plant_s = min(wall for wall, _ in plant_runs_s)
    batch_cpu_us = 1e6 * min(r.cpu_time_s for r in runs) / result.cycles
    plant_cpu_us = 1e6 * min(cpu for _, cpu in plant_runs_s) / (result.cycles - 1)
    simulated_s, cycles = result.simulated_time_s, result.cycles
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bench.mcap"
        bagexport.write_bag(result.recording, Path(tmp) / "warm.mcap", program_file=program, config=config)
        export_s = _best(repeats, lambda: _timed(lambda: bagexport.write_bag(result.recording, bag,
                                                                            program_file=program, config=config)))
        bag_bytes = bag.stat().st_size
        load_s = _best(repeats, lambda: _timed(lambda: bagio.load_recording(bag)))
    score_s = _best(repeats, lambda: _timed(lambda: score_recording(result.recording)))
    rclpy_s = _best(repeats, lambda: rclpy_serialize_s(result.recording, config))
    cdr_s = _best(repeats, lambda: cdrwrite_serialize_s(result.recording, config, program))
    batch_rtf = simulated_s / result.wall_time_s
    plant_rtf = (cycles - 1) * config.timing.control_period_s / plant_s
    load_us, score_us = (round(1e6 * t / cycles, 1) for t in (load_s, score_s))
    return {
        "program": program.name, "strategy": strategy, "cycles": cycles, "simulated_s": round(simulated_s, 3),
        "batch": {"wall_s": round(result.wall_time_s, 3), "realtime_factor": round(batch_rtf, 2),
                  "us_per_cycle": round(1e6 * result.wall_time_s / cycles, 1)},
        "batch_with_bag": {"wall_s": round(result.wall_time_s + export_s, 3),
                           "realtime_factor": round(simulated_s / (result.wall_time_s + export_s), 2),
                           "bag_write_us_per_cycle": round(1e6 * export_s / cycles, 1), "bag_bytes": bag_bytes},
        "plant_alone": {"wall_s": round(plant_s, 3), "realtime_factor": round(plant_rtf, 2),
                        "us_per_cycle": round(1e6 * plant_s / (cycles - 1), 1)},
        "plant_over_batch": round(plant_rtf / batch_rtf, 2),
        "cpu_us_per_cycle": {"batch": round(batch_cpu_us, 1), "plant_alone": round(plant_cpu_us, 1)},
        "batch_over_plant_cpu": round(batch_cpu_us / plant_cpu_us, 2),
        "bag_load_us_per_cycle": load_us, "score_us_per_cycle": score_us,
        "serialize_us_per_cycle": {"rclpy_serialize_message": round(1e6 * rclpy_s / cycles, 1),
                                   "cdrwrite": round(1e6 * cdr_s / cycles, 1)},
        "required": [
            judge("batch engine CPU per cycle ÷ plant alone's", batch_cpu_us / plant_cpu_us, upper=1.4, unit="x",
                  digits=2),
            judge("bag load (bagio.load_recording) per cycle", load_us, upper=250.0, unit="µs"),
            judge("scoring (score_recording) per cycle", score_us, upper=250.0, unit="µs"),
            judge("cdrwrite speed-up over rclpy serialize_message", rclpy_s / cdr_s, lower=3.0, unit="x"),
        ],
    }
