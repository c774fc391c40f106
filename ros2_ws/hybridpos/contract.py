"""The interface contract of DESIGN.md §2–§4 as data: topics, types, QoS, joint names, frame, stamps.

This module is ROS-free (the batch engine and the cores import it); `hybridpos.rosio` turns the specs
into rclpy objects. No topic string literal appears anywhere else in the code.

Stamps are integers in nanoseconds: t_k = k · control_period_ns. A sensor message stamped t_k describes
(t_k−1, t_k]; a command published in cycle k covers [t_k, t_k+1].
"""

from __future__ import annotations

from dataclasses import dataclass

CONTRACT_VERSION = 1
FRAME_ID = "machine"
AXES: tuple[str, str, str] = ("x", "y", "z")
SCANNER_JOINTS: tuple[str, str, str] = ("scan_x", "scan_y", "scan_z")
GRAVITY_M_S2 = 9.81
NS_PER_S = 1_000_000_000

SIM = "sim_node"
TRAJECTORY = "trajectory_node"
COMPENSATOR = "compensator_node"
SCANNER = "scanner_node"
NODES: tuple[str, ...] = (SIM, TRAJECTORY, COMPENSATOR, SCANNER)


@dataclass(frozen=True)
class QosSpec:
    """Reliability, history depth and durability of one topic (DESIGN §4)."""

    reliable: bool = True
    depth: int = 100
    transient_local: bool = False


# Per-cycle topics (changed from DESIGN §4's KEEP_LAST 100, VOLATILE; measured losses with those):
# - TRANSIENT_LOCAL: DDS discovery is asymmetric, so a writer can count a reader as matched before the reader
#   has matched the writer, and a VOLATILE reader never gets what was written in between (lost first cycles).
# - depth 10 000 (10 s at 1 kHz): a KEEP_LAST writer drops unacknowledged samples once its history is full,
#   so a reader starved of CPU for > 100 cycles lost messages (27-cycle gaps in bags under load).
# VOLATILE readers (Foxglove, viewers) stay compatible with these writers.
PER_CYCLE_DEPTH = 10_000
DEFAULT_QOS = QosSpec(reliable=True, depth=PER_CYCLE_DEPTH, transient_local=True)
EVENT_QOS = QosSpec(reliable=True, depth=100, transient_local=True)  # status/diagnostics: the first ones,
# published before a recorder matched, still reach it (measured: the t = 0 status was missing from bags)
LATCHED_QOS = QosSpec(reliable=True, depth=1, transient_local=True)


@dataclass(frozen=True)
class Topic:
    """One contract topic: name, ROS type, QoS, publishing node and the nodes that must receive it.

    `per_cycle` topics carry exactly one message per control cycle, stamped t_k, and are checked for
    contiguity by every consumer. The stamp of a message is the builtin_interfaces/Time at `stamp_offset`:
    the header right after the 4-byte CDR encapsulation (offset 4), the first transform's header for a
    tf2_msgs/TFMessage (after its sequence length, offset 8); a topic without one (`None`) is latched and
    describes the whole run (recorded at stamp 0).
    """

    name: str  # in the default namespace "/": "/" + relative
    type_name: str  # "pkg/msg/Type"
    publisher: str
    consumers: tuple[str, ...]
    per_cycle: bool = True
    qos: QosSpec = DEFAULT_QOS
    stamp_offset: int | None = 4  # byte offset of the builtin_interfaces/Time stamp in the CDR message; None: none

    @property
    def relative(self) -> str:
        """The name the nodes use: relative, so it resolves under the node's namespace (`__ns:=/m1` gives
        /m1/machine/command); in the default namespace it is `name`."""
        return self.name.lstrip("/")


CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", SIM, (TRAJECTORY,))
LINEAR_SCALE = Topic("/machine/linear_scale", "sensor_msgs/msg/JointState", SIM, (COMPENSATOR,))
ACCELEROMETER = Topic("/machine/accelerometer", "sensor_msgs/msg/Imu", SIM, (COMPENSATOR,))
DRIVE_CURRENT = Topic("/machine/drive_current", "sensor_msgs/msg/JointState", SIM, (COMPENSATOR,))
TCP_TRUE = Topic("/machine/tcp_true", "sensor_msgs/msg/PointCloud2", SIM, (SCANNER,))
PATH = Topic("/trajectory/path", "nav_msgs/msg/Path", TRAJECTORY, (), per_cycle=False, qos=LATCHED_QOS)
SETPOINT = Topic("/trajectory/setpoint", "trajectory_msgs/msg/JointTrajectory", TRAJECTORY, (COMPENSATOR, SCANNER))
STATUS = Topic("/trajectory/status", "diagnostic_msgs/msg/DiagnosticArray", TRAJECTORY, (), per_cycle=False,
               qos=EVENT_QOS)
MACHINE_COMMAND = Topic("/machine/command", "trajectory_msgs/msg/JointTrajectory", COMPENSATOR, (SIM,))
SCANNER_COMMAND = Topic("/scanner/command", "trajectory_msgs/msg/JointTrajectory", COMPENSATOR, (SCANNER,))
SCANNER_STATE = Topic("/scanner/state", "geometry_msgs/msg/Vector3Stamped", SCANNER, ())
TCP_ACTUAL = Topic("/tcp/actual", "sensor_msgs/msg/PointCloud2", SCANNER, (SIM,))  # sim: bounded lag
TCP_ERROR = Topic("/tcp/error", "geometry_msgs/msg/Vector3Stamped", SCANNER, ())
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "all", (), per_cycle=False,
                    qos=EVENT_QOS)

# The machine for viewers (rviz, Foxglove's 3D panel, tf2): sim_node's ground truth, never a compensator input.
# /tf and /joint_states every VIEW_EVERY_CYCLES cycles and at the last cycle (no lockstep, no contiguity check);
# /tf_static and the URDF once, latched, at stamp 0. VIEW_QOS: TRANSIENT_LOCAL as the event topics (a recorder
# matched late still gets the first ones), depth 1000 (10 s of sim time) so a starved reader loses none.
# tf2's listeners (RELIABLE, VOLATILE, depth 100) and robot_state_publisher's readers are compatible with them.
VIEW_EVERY_CYCLES = 10
VIEW_QOS = QosSpec(reliable=True, depth=1000, transient_local=True)
TF_STAMP_OFFSET = 8
TF = Topic("/tf", "tf2_msgs/msg/TFMessage", SIM, (), per_cycle=False, qos=VIEW_QOS, stamp_offset=TF_STAMP_OFFSET)
TF_STATIC = Topic("/tf_static", "tf2_msgs/msg/TFMessage", SIM, (), per_cycle=False, qos=LATCHED_QOS,
                  stamp_offset=TF_STAMP_OFFSET)
JOINT_STATES = Topic("/joint_states", "sensor_msgs/msg/JointState", SIM, (), per_cycle=False, qos=VIEW_QOS)
ROBOT_DESCRIPTION = Topic("/robot_description", "std_msgs/msg/String", SIM, (), per_cycle=False, qos=LATCHED_QOS,
                          stamp_offset=None)
VIEW_TOPICS: tuple[Topic, ...] = (TF, TF_STATIC, JOINT_STATES, ROBOT_DESCRIPTION)

TOPICS: tuple[Topic, ...] = (
    CLOCK, LINEAR_SCALE, ACCELEROMETER, DRIVE_CURRENT, TCP_TRUE, PATH, SETPOINT, STATUS,
    MACHINE_COMMAND, SCANNER_COMMAND, SCANNER_STATE, TCP_ACTUAL, TCP_ERROR, DIAGNOSTICS, *VIEW_TOPICS,
)
TOPICS_BY_NAME: dict[str, Topic] = {t.name: t for t in TOPICS}
SENSOR_TOPICS: tuple[Topic, ...] = (LINEAR_SCALE, ACCELEROMETER, DRIVE_CURRENT)
PER_CYCLE_TOPICS: tuple[Topic, ...] = tuple(t for t in TOPICS if t.per_cycle)
LAST_STAMP_TOPICS: tuple[Topic, ...] = (*PER_CYCLE_TOPICS, TF, JOINT_STATES)  # carry a message at the last cycle


def is_view_cycle(k: int, last_cycle: int | None) -> bool:
    """Whether cycle k publishes /tf and /joint_states: every VIEW_EVERY_CYCLES cycles and the last one."""
    return k % VIEW_EVERY_CYCLES == 0 or k == last_cycle


def topics_published_by(node: str) -> tuple[Topic, ...]:
    """The contract topics that `node` publishes (its own diagnostics included)."""
    return tuple(t for t in TOPICS if t.publisher in (node, "all"))


def replay_name(topic: Topic) -> str:
    """Where a re-run node's output goes during replay (DESIGN §8): /replay/<topic>."""
    return "/replay" + topic.name


def namespaced(name: str, namespace: str) -> str:
    """An absolute name in the default namespace moved under `namespace` ("/m1": /clock -> /m1/clock)."""
    namespace = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return namespace + name


def frame_prefix(namespace: str) -> str:
    """The TF frame prefix of a machine in `namespace`: "m1/" for /m1 (as robot_state_publisher's
    frame_prefix), "" in the default namespace."""
    ns = namespace.strip("/")
    return f"{ns}/" if ns else ""


# --- stamp arithmetic (integer nanoseconds) -----------------------------------------------------


def seconds_to_ns(t_s: float) -> int:
    """Round a time in seconds to integer nanoseconds."""
    return round(t_s * NS_PER_S)


def ns_to_seconds(t_ns: int) -> float:
    return t_ns / NS_PER_S


def stamp_ns(k: int, control_period_ns: int) -> int:
    """t_k = k · T in nanoseconds."""
    return k * control_period_ns


def cycle_of(t_ns: int, control_period_ns: int) -> int:
    """The cycle index k of stamp t_k; raises ValueError when t_ns is not on the control grid."""
    k, rest = divmod(t_ns, control_period_ns)
    if rest:
        raise ValueError(f"stamp {t_ns} ns is not a multiple of the control period {control_period_ns} ns")
    return k


def split_stamp(t_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of builtin_interfaces/Time for a non-negative stamp."""
    return divmod(t_ns, NS_PER_S)


def join_stamp(sec: int, nanosec: int) -> int:
    return sec * NS_PER_S + nanosec
