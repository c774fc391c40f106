"""Replay (DESIGN §8): re-run one node on a recorded bag, in lockstep, and record what it answers.

The node runs as its own console-script process in a private ROS_DOMAIN_ID with `remap_outputs` on, so its
per-cycle outputs go to /replay/<topic>, next to nothing recorded. Its parameters are restored from the bag:
the attached configuration (as `config_file`; for the controller side its view without the scenario's
variations and faults, as the run gave it: hybridpos.config.node_config), the run's last stamp
(`stop_time_s`), the recorded strategy parameters (compensator_node) or program (trajectory_node);
`--ros-args` given by the user come last and override them. Which topics a node reads and writes comes from
the contract (`node_io`): inputs are the topics that list it as a consumer, outputs the per-cycle topics it
publishes.

Live parameters: a compensator_node run whose parameters were set mid-run has in its bag a status
"compensator_node: parameters" stamped at the first cycle under the new values (compensator_node.node);
replay sets those values on the re-run node before it publishes that cycle's inputs, so it changes them at
the same cycle boundary.

Lockstep, cycle k: publish the recorded inputs stamped t_k (with /clock when recorded), then wait until
every output stamped t_k is back; a node that does not answer within `timeout_s` (the first cycle: at least
startup_timeout_s, as in the graph) ends the replay naming the stamp (RunFailed, exit 1). This order suits
every node: sim_node's outputs at t_k follow its inputs at t_k−1, scanner_node's use the scanner command of
t_k−1, the others' use inputs stamped t_k.
Open loop (`rate`): inputs go out at `rate` × real time without waiting; outputs are recorded as they come.

The new bag holds every recorded topic as recorded, the node's outputs under /replay/..., and what the
re-run node put on /diagnostics as /replay/diagnostics; attachments and metadata are kept, plus
`replay_*` entries.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace
from functools import partial
from pathlib import Path

import numpy as np

from compensator_node.strategy import PARAMETERS_STATUS, StrategySettings, setting_from_text
from hybridpos import cdrread, contract
from hybridpos.bagio import BagInfo, open_bag
from hybridpos.bagwriter import (
    CONFIG_ATTACHMENT,
    CONTRACT_VERSION_KEY,
    NAMESPACE_KEY,
    PROGRAM_ATTACHMENT,
    PROGRAM_NAME_KEY,
    BagWriter,
)
from hybridpos.config import config_from_dict, node_config, parse_yaml
from hybridpos.contract import Topic
from hybridpos.errors import BadInputError, BagError, RunFailed
from hybridpos.launcher import (
    Child,
    DomainLease,
    console_script,
    loopback_dds_environment,
    namespace_args,
    private_environment,
    ros_args,
    stop,
)
from hybridpos.run_failure import keep_logs

REPLAY_NODE_NAME = "hybridpos_replay"
REPLAY_DIAGNOSTICS = replace(contract.DIAGNOSTICS, name=contract.replay_name(contract.DIAGNOSTICS))
SPIN_S = 0.002
DRAIN_S = 1.0


@dataclass(frozen=True)
class NodeIo:
    """The contract topics one node reads (`inputs`) and the per-cycle topics it publishes (`outputs`)."""

    node: str
    inputs: tuple[Topic, ...]
    outputs: tuple[Topic, ...]

    @property
    def replayed(self) -> tuple[Topic, ...]:
        """The outputs as the re-run node publishes them: under /replay/..."""
        return tuple(replace(t, name=contract.replay_name(t)) for t in self.outputs)


def node_io(node: str) -> NodeIo:
    if node not in contract.NODES:
        raise BadInputError(f"unknown node '{node}'; one of: {', '.join(contract.NODES)}")
    return NodeIo(node, tuple(t for t in contract.TOPICS if node in t.consumers),
                  tuple(t for t in contract.topics_published_by(node) if t.per_cycle))


@dataclass(frozen=True)
class ReplayPlan:
    """What a replay of `io.node` on one bag needs: the cycles, the recorded inputs, the parameters."""

    info: BagInfo
    io: NodeIo
    stamps_ns: np.ndarray  # t_k of the replayed cycles
    inputs: dict[str, dict[int, bytes]]  # recorded input messages (and /clock) by stamp
    parameters: dict[str, object]  # restored node parameters, files excluded
    changes: dict[int, dict[str, object]]  # live parameters set mid-run: stamp of the first cycle -> values

    def expected(self, t_ns: int) -> list[str]:
        """The /replay/... topics the node must answer for t_k (its /clock only where one was recorded)."""
        clock = self.info.topics.get(contract.CLOCK.name)
        return [contract.replay_name(t) for t in self.io.outputs
                if t is not contract.CLOCK or (clock is not None and t_ns in self.inputs.get(t.name, {}))]


def _restored_parameters(node: str, metadata: dict[str, str]) -> dict[str, object]:
    """compensator_node's strategy parameters as recorded (StrategySettings names, typed as its defaults)."""
    if node != contract.COMPENSATOR:
        return {}
    out: dict[str, object] = {}
    for f in fields(StrategySettings):
        text = metadata.get(f.name, "")
        if text:
            out[f.name] = setting_from_text(f.name, text)
    return out


def _live_changes(node: str, info: BagInfo) -> dict[int, dict[str, object]]:
    """compensator_node's live parameter changes as recorded on /diagnostics (stamp -> values)."""
    channel = info.messages.get(contract.DIAGNOSTICS.name)
    if node != contract.COMPENSATOR or channel is None:
        return {}
    return {s.stamp_ns: {k: setting_from_text(k, v) for k, v in s.values.items()}
            for data in channel.data for s in cdrread.diagnostic_array(data)
            if s.name == f"{contract.COMPENSATOR}: {PARAMETERS_STATUS}"}


def plan_replay(info: BagInfo, node: str) -> ReplayPlan:
    """Check that the bag can drive `node` and collect its inputs; BagError names what is missing."""
    io = node_io(node)
    version = info.metadata.get(CONTRACT_VERSION_KEY)
    if version != str(contract.CONTRACT_VERSION):
        raise BagError(f"{info.path}: recorded with contract version {version or '(none: not a hybridpos bag)'}, "
                       f"this hybridpos speaks version {contract.CONTRACT_VERSION}; record the run again")
    missing = [f"{t.name} ({t.type_name})" for t in io.inputs
               if t.name not in info.topics or info.topics[t.name].count == 0]
    if CONFIG_ATTACHMENT not in info.attachments:
        missing.append(f"the '{CONFIG_ATTACHMENT}' attachment")
    if node == contract.TRAJECTORY and PROGRAM_ATTACHMENT not in info.attachments:
        missing.append(f"the '{PROGRAM_ATTACHMENT}' attachment")
    if missing:
        raise BagError(f"{info.path}: {node} needs {', '.join(missing)}, which the bag does not hold; "
                       "replay a bag of a full run (hybridpos run PROGRAM --bag PATH)")
    for t in io.inputs:
        if info.topics[t.name].type_name != t.type_name:
            raise BagError(f"{info.path}: topic {t.name} has type {info.topics[t.name].type_name}, the contract "
                           f"says {t.type_name}")
    carried = [t for t in (*io.inputs, contract.CLOCK) if t.name in info.messages]
    inputs = {t.name: dict(zip(info.messages[t.name].log_time_ns, info.messages[t.name].data))
              for t in dict.fromkeys(carried)}
    per_cycle = [inputs[t.name] for t in io.inputs if t is not contract.CLOCK]
    stamps = sorted(set.intersection(*(set(m) for m in per_cycle)) if per_cycle else inputs[contract.CLOCK.name])
    if not stamps:
        raise BagError(f"{info.path}: no stamp at which every input of {node} was recorded")
    return ReplayPlan(info, io, np.array(stamps, dtype=np.int64), inputs,
                      _restored_parameters(node, info.metadata), _live_changes(node, info))


@dataclass(frozen=True)
class ReplayResult:
    out_path: Path
    cycles: int
    replayed: dict[str, int]  # /replay/... topic -> messages recorded
    wall_time_s: float


def default_out_path(bag: Path, node: str) -> Path:
    return bag.with_name(f"{bag.stem}_replay_{node}.mcap")


def replay(bag: str | Path, node: str, *, out_path: Path | None = None, rate: float | None = None,
           user_ros_args: Sequence[str] = (), timeout_s: float | None = None,
           progress: Callable[[int, int], None] | None = None) -> ReplayResult:
    """Re-run `node` on `bag` (lockstep, or open loop at `rate` × real time) and write the new bag.

    `timeout_s` (default: the recorded config's lockstep_timeout_s) bounds the wait for each cycle's
    answer; `progress(k, cycles)` is called as cycles complete.
    """
    bag = Path(bag)
    if rate is not None and not rate > 0:
        raise BadInputError(f"--rate must be > 0 (a multiple of real time), got {rate}")
    plan = plan_replay(open_bag(bag), node)
    out_path = out_path or default_out_path(bag, node)
    if out_path.resolve() == bag.resolve():
        raise BadInputError(f"--out {out_path} is the bag being replayed; choose another path")
    with tempfile.TemporaryDirectory(prefix="hybridpos-replay-") as tmp:  # removed on every exit path
        try:
            return _replay(bag, node, plan, out_path, rate, user_ros_args, timeout_s, progress, Path(tmp))
        except (RunFailed, BadInputError) as exc:  # its message names the node's log: keep it
            exc.args = (_with_kept_logs(str(exc), Path(tmp)), *exc.args[1:])  # the same error, its attributes kept
            raise


def _with_kept_logs(message: str, work: Path) -> str:
    """`message` naming the copy of `work` kept in ROS's log directory instead of `work` itself."""
    if str(work) not in message:
        return message
    try:
        return message.replace(str(work), str(keep_logs(work)))
    except OSError as exc:
        return f"{message}\n(the node's log could not be kept: {exc.strerror or exc})"


def _replay(bag: Path, node: str, plan: ReplayPlan, out_path: Path, rate: float | None,
            user_ros_args: Sequence[str], timeout_s: float | None, progress: Callable[[int, int], None] | None,
            work: Path) -> ReplayResult:
    config = config_from_dict(parse_yaml(plan.info.attachments[CONFIG_ATTACHMENT].data.decode()),
                              f"{bag}: attached configuration")
    config_file = work / "config.yaml"
    config_file.write_text(node_config(config, node).to_yaml())
    timeout_s = timeout_s or config.timing.lockstep_timeout_s
    startup_s = config.timing.startup_timeout_s
    params: dict[str, object] = {**plan.parameters, "config_file": str(config_file),
                                 "stop_time_s": contract.ns_to_seconds(int(plan.stamps_ns[-1])),
                                 "remap_outputs": True}
    if node == contract.TRAJECTORY:
        program = work / (plan.info.metadata.get(PROGRAM_NAME_KEY) or "program.ngc")
        program.write_bytes(plan.info.attachments[PROGRAM_ATTACHMENT].data)
        params["program_file"] = str(program)
    namespace = plan.info.metadata.get(NAMESPACE_KEY, "")  # a machine recorded under a namespace: re-run in it
    argv = [console_script(node), *ros_args(params), *namespace_args(namespace),
            *(["--ros-args", *user_ros_args] if user_ros_args else [])]
    metadata = {**plan.info.metadata, "replay_node": node, "replay_of": str(bag),
                "replay_mode": "lockstep" if rate is None else f"open_loop_x{rate:g}",
                "replay_ros_args": " ".join(argv[1:])}
    topics = [t for t in contract.TOPICS if t.name in plan.info.topics]
    with BagWriter(out_path, topics=[*topics, *plan.io.replayed, REPLAY_DIAGNOSTICS], metadata=metadata) as writer:
        for a in plan.info.attachments.values():
            writer.attach(a.name, a.data, a.media_type)
        for t in topics:
            channel = plan.info.messages[t.name]
            for data, receive_ns in zip(channel.data, channel.publish_time_ns):
                writer.write(t.name, data, int(receive_ns))
        child = Child(node, argv, work / f"{node}.log")
        started = time.monotonic()
        session = _Session(plan, child, writer, timeout_s, startup_s, progress, config.timing.control_period_ns)
        session.run(rate)
        wall = time.monotonic() - started
    return ReplayResult(out_path, session.cycles(len(plan.stamps_ns)),
                        {name: len(s) for name, s in session.answered.items()}, wall)


class _Session:
    """One replay's ROS side: a private domain, the re-run node's process and the replay's own node."""

    def __init__(self, plan: ReplayPlan, child: Child, writer: BagWriter, timeout_s: float, startup_s: float,
                 progress: Callable[[int, int], None] | None, period_ns: int) -> None:
        self.plan, self.child, self.writer, self.period_ns = plan, child, writer, period_ns
        self.timeout_s, self.startup_s, self.progress = timeout_s, startup_s, progress
        self.answered: dict[str, set[int]] = {t.name: set() for t in plan.io.replayed}

    def run(self, rate: float | None) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter_client import AsyncParameterClient

        from hybridpos.bagwriter import header_stamp_ns
        from hybridpos.rosio import qos_profile, topic_class

        lease = DomainLease()
        os.environ.update(loopback_dds_environment())  # this process' participant too (read at its creation)
        context = Context()
        rclpy.init(context=context, domain_id=lease.domain_id)
        node = None
        try:
            node = Node(REPLAY_NODE_NAME, context=context,
                        namespace=self.plan.info.metadata.get(NAMESPACE_KEY) or None)  # names relative to it
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            order = [t for t in (contract.CLOCK, *self.plan.io.inputs) if t.name in self.plan.inputs]
            pubs = {t.name: node.create_publisher(topic_class(t), t.relative, qos_profile(t.qos))
                    for t in dict.fromkeys(order)}

            def on_output(name: str, data: bytes) -> None:
                self.writer.write(name, data, time.time_ns())
                if name in self.answered:
                    self.answered[name].add(header_stamp_ns(data))

            subs = [node.create_subscription(topic_class(t), t.relative, partial(on_output, t.name),
                                             qos_profile(t.qos), raw=True)
                    for t in (*self.plan.io.replayed, REPLAY_DIAGNOSTICS)]
            self.parameters = AsyncParameterClient(node, self.plan.io.node) if self.plan.changes else None
            self.child.start(private_environment(lease.domain_id))
            needed = [pubs[t.name] for t in self.plan.io.inputs]
            self._spin_until(executor, lambda: all(p.get_subscription_count() for p in needed)
                             and all(s.get_publisher_count() for s in subs[:-1]), self.startup_s,
                             lambda: f"{self.plan.io.node} did not connect within {self.startup_s:g} s "
                                     "(startup_timeout_s)")
            self._cycles(executor, pubs, rate)
        finally:
            stop([self.child])
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown(context=context)
            lease.release()

    def _cycles(self, executor: object, pubs: dict[str, object], rate: float | None) -> None:
        stamps = self.plan.stamps_ns.tolist()
        t0_wall = time.monotonic()
        for k, t_ns in enumerate(stamps):
            if rate is not None:
                due = t0_wall + contract.ns_to_seconds(t_ns - stamps[0]) / rate
                self._spin_until(executor, lambda due=due: time.monotonic() >= due, None, str)
            if t_ns in self.plan.changes:
                self._set_parameters(executor, t_ns)
            for name, pub in pubs.items():
                data = self.plan.inputs[name].get(t_ns)
                if data is not None:
                    pub.publish(data)
            if rate is None or k == len(stamps) - 1:  # the first answer may come after the node's start-up
                self._await_answer(executor, t_ns, stamps[k - 1] if k else None,
                                   max(self.startup_s, self.timeout_s) if k == 0 else self.timeout_s)
            if self.progress:
                self.progress(self.cycles(k + 1), self.cycles(len(stamps)))

    def cycles(self, inputs: int) -> int:
        """The control cycles the first `inputs` input stamps cover (trajectory_node's inputs are /clock, one
        every `clock_every_cycles`; every other node's come once per cycle)."""
        stamps = self.plan.stamps_ns
        return int(stamps[inputs - 1] - stamps[0]) // self.period_ns + 1

    def _set_parameters(self, executor: object, t_ns: int) -> None:
        """Set the live parameters recorded at t_k on the re-run node (it applies them at its next cycle)."""
        from rclpy.parameter import Parameter

        values = self.plan.changes[t_ns]
        assert self.parameters is not None
        self._spin_until(executor, lambda: self.parameters.services_are_ready(), self.startup_s,
                         lambda: f"{self.plan.io.node}'s parameter services did not come up")
        future = self.parameters.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        self._spin_until(executor, future.done, self.timeout_s,
                         lambda: f"{self.plan.io.node} did not answer the parameter set of stamp {t_ns} ns")
        refused = [r.reason for r in future.result().results if not r.successful]
        if refused:
            raise RunFailed(f"{self.plan.io.node} refused the parameters recorded at stamp {t_ns} ns: "
                            f"{'; '.join(refused)}")

    def _await_answer(self, executor: object, t_ns: int, previous_ns: int | None, timeout_s: float) -> None:
        expected = self.plan.expected(t_ns)

        def missing() -> list[str]:
            return [name for name in expected if t_ns not in self.answered[name]]

        def stopped() -> str:
            last = "no cycle" if previous_ns is None else f"stamp {previous_ns} ns"
            return (f"{self.plan.io.node} stopped answering at stamp {t_ns} ns "
                    f"({contract.ns_to_seconds(t_ns):.6f} s): no {', '.join(missing())} within {timeout_s:g} s "
                    f"(it answered up to {last}); log: {self.child.log_path}")

        self._spin_until(executor, lambda: not missing(), timeout_s, stopped)

    def _spin_until(self, executor: object, done: Callable[[], bool], timeout_s: float | None,
                    why: Callable[[], str]) -> None:
        """Spin until `done()`; RunFailed at the deadline or when the re-run node exits (exit 0 after its last
        cycle is its normal end: what it sent, acknowledged before it exited, is taken first)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not done():
            code = self.child.poll()
            if code == 0:
                drained = time.monotonic() + DRAIN_S
                while not done() and time.monotonic() < drained:
                    executor.spin_once(timeout_sec=SPIN_S)  # type: ignore[attr-defined]
                if done():
                    return
            if code is not None:
                tail = self.child.tail()
                error = BadInputError if code == 2 else RunFailed
                raise error(f"{self.plan.io.node} exited with code {code} during the replay. Last lines of "
                            f"{self.child.log_path}:\n{tail}")
            if deadline is not None and time.monotonic() > deadline:
                raise RunFailed(why())
            executor.spin_once(timeout_sec=SPIN_S)  # type: ignore[attr-defined]
