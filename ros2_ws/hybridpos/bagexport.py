"""A batch run as a bag: the Recording written as the ROS engine's recorder writes the graph (DESIGN §8).

Same topics, types, stamps, attachments and metadata keys as a bag of `hybridpos run --engine ros`, so
`score`, `inspect`, `plot` and `replay` read both alike. Per topic, the messages are what the node would
publish (hybridpos.cdrwrite, vectorised): sim_node's /clock (every `clock_every_cycles` and at the last
cycle), sensors and tcp_true; trajectory_node's path (once, stamp 0), setpoints and status (on every
change); compensator_node's commands; scanner_node's state, TCP and error; sim_node's view of the machine
(robot_description and /tf_static at stamp 0, /tf and /joint_states at the view cycles) from the recording's
frames; /diagnostics, one status per message as the nodes publish them (hybridpos.diagnostics: the same
statuses, rate-limited by stamp).

Stamps are the cycles' t_k; publish_time (the recorder's receive time) is the stamp as well, so an export
is deterministic. The CDR padding bytes are zero, where rmw leaves them unset: decoded messages are equal.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import IO

import numpy as np

from hybridpos import cdrwrite, contract
from hybridpos.bagwriter import CONFIG_ATTACHMENT, PROGRAM_ATTACHMENT, PROGRAM_NAME_KEY, BagWriter, media_type
from hybridpos.config import MachineConfig, Timing
from hybridpos.recording import FineSeries, FrameSeries, PvaSeries, Recording
from trajectory_node.gcode import load_program
from trajectory_node.planner import PlannedPath, plan_path
from trajectory_node.stream import STATUS_NAME, status_report

CONFIG_FILE_NAME = "config.yaml"  # the name the ROS engine gives the resolved configuration it attaches
PATH_SPACING_M = 1e-3  # trajectory_node's /trajectory/path spacing


def fine_times_s(timing: Timing) -> np.ndarray:
    """Fine sample times relative to t_k, as sim_node's plant computes them: h·(i − n), i = 1..n."""
    n = timing.physics_steps_per_cycle
    return timing.physics_period_s * (np.arange(1, n + 1) - n)


def _clock_stamps(stamps_ns: np.ndarray, timing: Timing) -> np.ndarray:
    k = np.arange(len(stamps_ns))
    return stamps_ns[(k % timing.clock_every_cycles == 0) | (k == len(k) - 1)]


def _fine_rows(stamps_ns: np.ndarray, fine: FineSeries, timing: Timing) -> np.ndarray:
    t_rel_s = fine_times_s(timing)
    expected = stamps_ns[:, None] + np.round(t_rel_s * contract.NS_PER_S).astype(np.int64)
    if fine.times_ns.shape != (expected.size,) or np.any(fine.times_ns != expected.reshape(-1)):
        raise ValueError(f"fine samples are not {len(t_rel_s)} per cycle at the physics steps of (t_k−1, t_k]")
    return cdrwrite.fine_cloud_rows(stamps_ns, t_rel_s, fine.points_m)


def _pva_rows(series: PvaSeries, joints: tuple[str, ...], period_ns: int) -> np.ndarray:
    return cdrwrite.joint_trajectory_rows(series.stamps_ns, joints, period_ns, (series.p0, series.v0, series.a0),
                                          (series.p1, series.v1, series.a1))


def _view_streams(frames: FrameSeries) -> list[tuple[contract.Topic, np.ndarray, np.ndarray | list[bytes]]]:
    """sim_node's robot_description and /tf_static (stamp 0), /tf of the moving frames and /joint_states."""
    static = [i for i, s in enumerate(frames.static) if s]
    moving = [i for i, s in enumerate(frames.static) if not s]

    def tf(which: list[int], stamps: np.ndarray, rows: slice) -> np.ndarray:
        return cdrwrite.transform_rows(stamps, [frames.parents[i] for i in which], [frames.names[i] for i in which],
                                       frames.translations_m[rows][:, which], frames.rotations_xyzw[rows][:, which])

    zero, stamps = np.zeros(1, dtype=np.int64), frames.stamps_ns
    return [
        (contract.ROBOT_DESCRIPTION, zero, [cdrwrite.string(frames.robot_description)]),
        (contract.TF_STATIC, zero, tf(static, zero, slice(0, 1))),
        (contract.TF, stamps, tf(moving, stamps, slice(None))),
        (contract.JOINT_STATES, stamps, cdrwrite.joint_state_rows(stamps, contract.AXES,
                                                                  position=frames.joint_position_m,
                                                                  velocity=frames.joint_velocity_m_s)),
    ]


def _status_messages(path: PlannedPath, program_name: str, stamps_ns: np.ndarray) -> tuple[np.ndarray, list[bytes]]:
    """trajectory_node's /trajectory/status: one DiagnosticArray whenever the status at t_k changes."""
    out_stamps, out = [], []
    last = None
    for t_ns in stamps_ns.tolist():
        status = path.status_at(contract.ns_to_seconds(t_ns))
        if status == last:
            continue
        last = status
        message, values = status_report(program_name, status)
        out_stamps.append(t_ns)
        out.append(cdrwrite.diagnostic_array(t_ns, [(0, STATUS_NAME, message, contract.TRAJECTORY, values)]))
    return np.array(out_stamps, dtype=np.int64), out


def bag_messages(recording: Recording, path: PlannedPath, program_name: str,
                 timing: Timing) -> Iterator[tuple[str, int, bytes]]:
    """(topic, stamp in ns, CDR message) of every message of the run, in stamp order, topics in cycle order per stamp.

    `path` is the run's planned path and `program_name` the program file as trajectory_node names it.
    """
    r, c = recording, contract
    period = r.control_period_ns
    stamps = r.setpoint.stamps_ns
    status_stamps, status = _status_messages(path, program_name, stamps)
    streams: list[tuple[contract.Topic, np.ndarray, np.ndarray | list[bytes]]] = [
        (c.PATH, np.zeros(1, dtype=np.int64), [cdrwrite.path(path.path_points(PATH_SPACING_M))]),
        (c.CLOCK, clock := _clock_stamps(stamps, timing), cdrwrite.clock_rows(clock)),
        (c.LINEAR_SCALE, stamps, cdrwrite.joint_state_rows(stamps, c.AXES, position=r.scale_position.values,
                                                           velocity=r.scale_velocity.values)),
        (c.ACCELEROMETER, stamps, cdrwrite.imu_rows(stamps, r.specific_force.values)),
        (c.DRIVE_CURRENT, stamps, cdrwrite.joint_state_rows(stamps, c.AXES, effort=r.drive_current.values)),
        (c.TCP_TRUE, stamps, _fine_rows(stamps, r.tcp_true, timing)),
        (c.SETPOINT, stamps, _pva_rows(r.setpoint, c.AXES, period)),
        (c.STATUS, status_stamps, status),
        (c.MACHINE_COMMAND, stamps, _pva_rows(r.machine_command, c.AXES, period)),
        (c.SCANNER_COMMAND, stamps, _pva_rows(r.scanner_command, c.SCANNER_JOINTS, period)),
        (c.SCANNER_STATE, stamps, cdrwrite.vector3_stamped_rows(stamps, r.scanner_state.values)),
        (c.TCP_ACTUAL, stamps, _fine_rows(stamps, r.tcp_actual, timing)),
        (c.TCP_ERROR, stamps, cdrwrite.vector3_stamped_rows(stamps, r.tcp_error.values)),
        *(_view_streams(r.frames) if r.frames is not None else ()),
        (c.DIAGNOSTICS, np.array([d.stamp_ns for d in r.diagnostics], dtype=np.int64),
         [cdrwrite.diagnostic_array(d.stamp_ns, [(d.level, d.name, d.message, d.node, d.values)])
          for d in r.diagnostics]),
    ]
    all_stamps = np.concatenate([s for _, s, _ in streams])
    which = np.concatenate([np.full(len(s), i) for i, (_, s, _) in enumerate(streams)])
    index = np.concatenate([np.arange(len(s)) for _, s, _ in streams])
    for j in np.lexsort((which, all_stamps)).tolist():
        topic, _, rows = streams[which[j]]
        row = rows[index[j]]
        yield topic.name, int(all_stamps[j]), row if isinstance(row, bytes) else row.tobytes()


def write_bag(recording: Recording, output: str | Path | IO[bytes], *, program_file: str | Path,
              config: MachineConfig) -> int:
    """Write the batch run `recording` of `program_file` under `config` as a bag; returns the message count."""
    program_file = Path(program_file)
    resolved = program_file.resolve()
    path = plan_path(load_program(resolved, travel=config.travel), config.path_limits)
    metadata = {**recording.metadata, "program": str(program_file), "config_hash": config.config_hash(),
                PROGRAM_NAME_KEY: program_file.name}
    count = 0
    with BagWriter(output, metadata=metadata) as bag:
        bag.attach(PROGRAM_ATTACHMENT, resolved.read_bytes(), media_type(program_file.name))
        bag.attach(CONFIG_ATTACHMENT, recording.config_yaml, media_type(CONFIG_FILE_NAME))
        for topic, stamp_ns, data in bag_messages(recording, path, str(resolved), config.timing):
            bag.write(topic, data, stamp_ns)
            count += 1
    return count
