"""Setpoint streaming (ROS-free): the two-point PVA setpoint of cycle k from the planned path.

trajectory_node publishes exactly this, and the batch engine calls the same function, so both engines
feed the compensator bit-identical setpoints.
"""

from __future__ import annotations

import numpy as np

from hybridpos import contract
from hybridpos.pva import Pva, PvaSegment
from trajectory_node.planner import PathStatus, PathStream, PlannedPath

STATUS_NAME = f"{contract.TRAJECTORY}: status"


def setpoint_segment(path: PlannedPath | PathStream, k: int, period_ns: int) -> PvaSegment:
    """The setpoint for [t_k, t_k+1]: the path's p, v, a at both ends."""
    t0_ns = contract.stamp_ns(k, period_ns)
    p, v, a = path.sample(np.array([t0_ns, t0_ns + period_ns]) / contract.NS_PER_S)
    return PvaSegment(t0_ns, period_ns / contract.NS_PER_S, Pva(p[0], v[0], a[0]), Pva(p[1], v[1], a[1]))


def setpoint_segments(path: PlannedPath, n: int, period_ns: int) -> tuple[np.ndarray, list[PvaSegment]]:
    """Samples (n + 1, 3, 3) of the path's p, v, a at t_0 … t_n and the setpoints of cycles 0 … n − 1 on them, in
    one call, for the batch engine: the numbers of `setpoint_segment` (plain-float sampling of every time, as its
    two-time calls use), setpoint k's end the same arrays as setpoint k + 1's start."""
    t_s = np.arange(n + 1, dtype=np.int64) * period_ns / contract.NS_PER_S
    samples = np.stack(path.sample(t_s, small=True), axis=1)
    period_s, pva = period_ns / contract.NS_PER_S, [Pva(*row) for row in samples]
    return samples, [PvaSegment(contract.stamp_ns(k, period_ns), period_s, pva[k], pva[k + 1]) for k in range(n)]


def status_report(program_name: str, status: PathStatus) -> tuple[str, dict[str, str]]:
    """The /trajectory/status message text and key-values of a path status (the node and batch bags)."""
    values = {"program": program_name, "line": str(status.line), "segment_index": str(status.move_index),
              "laser_on": str(status.laser_on).lower(), "done": str(status.done).lower()}
    return ("done" if status.done else f"line {status.line}"), values
