"""A recorded run as arrays: what scoring, plotting and replay read, whichever engine produced it.

The ROS engine's bag is loaded into a `Recording` by hybridpos.bagio; the batch engine builds one directly.
Stamps are integer nanoseconds (DESIGN §3); fine samples carry absolute integer-ns times.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class PvaSeries:
    """Two-point PVA commands, one per cycle: stamps (K,) and start/end p, v, a, each (K, n)."""

    stamps_ns: np.ndarray
    p0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray
    p1: np.ndarray
    v1: np.ndarray
    a1: np.ndarray


@dataclass(frozen=True)
class VectorSeries:
    """One 3-vector (or n-vector) per cycle: stamps (K,) and values (K, n)."""

    stamps_ns: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class FineSeries:
    """Fine samples (one per physics step): absolute times (N,) in integer ns and points (N, 3) in m."""

    times_ns: np.ndarray
    points_m: np.ndarray


@dataclass(frozen=True)
class Diagnostic:
    stamp_ns: int
    node: str
    level: int  # diagnostic_msgs/DiagnosticStatus level: 0 OK, 1 WARN, 2 ERROR, 3 STALE
    name: str
    message: str
    values: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class FrameSeries:
    """The machine as sim_node shows it to viewers (sim_node.frames, sim_node.urdf): the URDF, the frames
    (names, parents, which are static) and, at each view cycle (contract.is_view_cycle), the frames'
    parent-relative translations (K, F, 3) and rotations (K, F, 4, as x, y, z, w) and the drive joints'
    positions and velocities (K, 3); the static frames' values are those of the first row."""

    robot_description: str
    names: tuple[str, ...]
    parents: tuple[str, ...]
    static: tuple[bool, ...]
    stamps_ns: np.ndarray
    translations_m: np.ndarray
    rotations_xyzw: np.ndarray
    joint_position_m: np.ndarray
    joint_velocity_m_s: np.ndarray


@dataclass(frozen=True)
class Recording:
    """Everything one run produced, in SI units."""

    config_yaml: str
    program_name: str
    program_text: str
    metadata: dict[str, str]
    control_period_ns: int
    setpoint: PvaSeries
    machine_command: PvaSeries
    scanner_command: PvaSeries
    scale_position: VectorSeries
    scale_velocity: VectorSeries
    specific_force: VectorSeries
    drive_current: VectorSeries
    tcp_true: FineSeries
    tcp_actual: FineSeries
    scanner_state: VectorSeries
    tcp_error: VectorSeries
    diagnostics: tuple[Diagnostic, ...] = ()
    frames: FrameSeries | None = None  # the batch engine's; not decoded from bags
    cut: bool = False  # True when the bag was recovered up to its last complete chunk
    extra: dict[str, Any] = field(default_factory=dict)
