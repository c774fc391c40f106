"""What every hybridpos node shares: common parameters, contract publishers that hold messages until their
consumers are matched, stamped subscriptions, the lockstep watchdog, diagnostics and the `main()` shape.

Start-up (DESIGN §3): a contract publisher queues what it is given until it is matched with every contract
consumer of its topic (plus `extra_subscribers`, e.g. the recorder), so nothing published before discovery
completes is lost; sim_node's first cycle therefore goes out only when every subscriber is matched.

Time: every node runs with `use_sim_time` (the graph's time is sim_node's /clock), and nothing runs on a
sim-time timer: the watchdog (and sim_node's realtime pacing) run on the steady clock, so they fire before the
first /clock and whatever /clock does. End: once a node has done the run's last cycle (`stop_time_s`) and
every reader acknowledged its outputs, it exits 0 by itself.

Names: topics are the contract's relative names, so `__ns:=/m1` moves the whole machine (with /clock remapped
to /m1/clock for rclpy's time source) and TF frame ids get the prefix "m1/". Parameters are read-only but
for the ones a node declares `live` (compensator_node's strategy settings that may change mid-run).
"""

from __future__ import annotations

import gc
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future

from hybridpos import contract
from hybridpos.config import DEFAULT_CONFIG, MachineConfig, load_config
from hybridpos.contract import Topic
from hybridpos.diagnostics import ERROR, StatusLog
from hybridpos.errors import BadInputError, HybridposError, LockstepError
from hybridpos.lockstep import Watchdog
from hybridpos.recording import Diagnostic
from hybridpos.rosio import qos_profile, to_time, topic_class

WATCHDOG_PERIOD_S = 0.05


class ContractPublisher:
    """A publisher on a contract topic that holds messages until `required` subscribers are matched; a message
    is a message object or its serialized CDR bytes (hybridpos.rawio), which rclpy publishes as they are."""

    def __init__(self, node: Node, topic: Topic, name: str, required: int) -> None:
        self.topic = topic
        self._pub = node.create_publisher(topic_class(topic), name, qos_profile(topic.qos))
        self._required = required
        self._matched = required == 0
        self._held: list[Any] = []

    @property
    def matched(self) -> bool:
        """At least `required` subscriptions matched. Counting is enough because every run has a private
        ROS_DOMAIN_ID (graph info by node name is not: rmw_fastrtps reports some subscribers as
        _NODE_NAME_UNKNOWN_ for seconds)."""
        if not self._matched and self._pub.get_subscription_count() >= self._required:
            self._matched = True
        return self._matched

    def publish(self, msg: Any) -> None:
        if self._held or not self.matched:
            self._held.append(msg)
            self.flush()
        else:
            self._pub.publish(msg)

    def flush(self) -> bool:
        """Send held messages once matched; True when nothing is held."""
        if self._held and self.matched:
            for msg in self._held:
                self._pub.publish(msg)
            self._held.clear()
        return not self._held

    def acknowledged(self) -> bool:
        """Nothing held, and every reliable reader acknowledged every message published."""
        return self.flush() and self._pub.wait_for_all_acked(Duration(seconds=0))


class ContractNode(Node):
    """Base of the four nodes: parameters `config_file`, `stop_time_s`, `extra_subscribers`, `remap_outputs`."""

    node_name = ""  # the contract name (hybridpos.contract.NODES) of the subclass
    timer_driven = False  # True for a node whose cycle runs on a periodic timer (sim_node in realtime mode)

    def __init__(self, name: str, **node_options: Any) -> None:
        super().__init__(name, **node_options)
        self._contract_pubs: list[ContractPublisher] = []
        self._checks: dict[str, Callable[[Any], Any]] = {}
        self._float_parameters: set[str] = set()
        self.frame_prefix = contract.frame_prefix(self.get_namespace())
        self.frame_id = self.frame_prefix + contract.FRAME_ID
        config_file = self.declare(
            "config_file", str(DEFAULT_CONFIG), "resolved machine configuration YAML (hybridpos.config)")
        self.config: MachineConfig = load_config(config_file)
        self.period_ns = self.config.timing.control_period_ns
        self.period_s = self.config.timing.control_period_s
        stop_time_s = self.declare("stop_time_s", 0.0, "last stamp of the run in s; 0 runs until stopped",
                                   lo=0.0, hi=1e6)
        self.last_cycle: int | None = round(stop_time_s / self.period_s) if stop_time_s > 0 else None
        self._extra = self.declare("extra_subscribers", 0, "subscribers beyond the contract's own to wait "
                                   "for before publishing (1 when the recorder runs)", lo=0, hi=16)
        self._remap = self.declare("remap_outputs", False, "publish outputs under /replay/... (replay)")
        self.watchdog = Watchdog(self.config.timing.lockstep_timeout_s, self.config.timing.startup_timeout_s)
        self._startup_deadline_s = time.monotonic() + self.config.timing.startup_timeout_s
        self._diag_pub = self.contract_publisher(contract.DIAGNOSTICS)
        self.status_log = StatusLog(self.get_name(), self.period_ns)
        self.stopped = Future()  # completes with the error that ends the node (see guarded), None at its end
        self._done_since_s: float | None = None
        self.add_pre_set_parameters_callback(self._as_declared_types)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.steady_timer(WATCHDOG_PERIOD_S, self._on_watchdog)

    def steady_timer(self, period_s: float, callback: Callable[[], None]) -> None:
        """A guarded timer on the steady clock: it runs whatever /clock does (use_sim_time)."""
        self.create_timer(period_s, self.guarded(callback), clock=Clock(clock_type=ClockType.STEADY_TIME))

    def guarded(self, callback: Callable[..., None]) -> Callable[..., None]:
        """Wrap a callback so an exception ends the node through `stopped` under any executor
        (rclpy's EventsExecutor swallows exceptions raised in callbacks)."""

        def run(*args: Any) -> None:
            if self.stopped.done():
                return
            try:
                callback(*args)
            except Exception as exc:
                self.stopped.set_result(exc)

        return run

    # --- parameters ---------------------------------------------------------------------------------

    def declare(self, name: str, default: Any, description: str, *, lo: float | None = None,
                hi: float | None = None, choices: tuple[str, ...] = (),
                check: Callable[[Any], Any] | None = None, live: bool = False) -> Any:
        """Declare a parameter with description and range (or choices) and return its validated value.

        The value given on the command line (`-p name:=value`) is checked before rclpy sees it, by `check` (e.g.
        the StrategySettings model, so the node refuses a value with the same message as the CLI) or else by
        type, range and choices; an integer is a valid value of a float parameter. A bad value ends the node with
        one line naming the parameter (exit 2), never an rclpy traceback. A parameter is read-only unless `live`
        (the subclass applies a change of it at run time: `_on_set_parameters`)."""
        descriptor = ParameterDescriptor(description=description + (f" (one of: {', '.join(choices)})"
                                                                     if choices else ""), read_only=not live)
        if isinstance(default, float):
            self._float_parameters.add(name)
        if lo is not None and hi is not None and isinstance(default, float):
            descriptor.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
        elif lo is not None and hi is not None and isinstance(default, int) and not isinstance(default, bool):
            descriptor.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        validate = check or (lambda v: check_parameter(name, v, default, lo, hi, choices))
        self._checks[name] = validate
        override = self._parameter_overrides.get(name)  # rclpy's -p values, read before declaring
        try:
            value = validate(default if override is None else override.value)
        except BadInputError as exc:
            raise BadInputError(f"parameter {exc}" if str(exc).startswith(f"'{name}'") else
                                f"parameter '{name}': {exc}") from None
        return self.declare_parameter(name, value, descriptor, ignore_override=True).value

    def _as_declared_types(self, params: list[Parameter]) -> list[Parameter]:
        """An integer set on a float parameter (`ros2 param set ... cutoff_frequency_hz 5`) becomes a float."""
        return [Parameter(p.name, value=float(p.value)) if p.name in self._float_parameters
                and p.type_ == Parameter.Type.INTEGER else p for p in params]

    def _refusal(self, params: list[Parameter]) -> SetParametersResult | None:
        """Our check's refusal of a set of live parameters, or None: rclpy's parameter service would refuse a value
        outside the descriptor's range in its own words before any callback sees it. Read-only and undeclared
        parameters are left to rclpy."""
        for p in params:
            if p.name in self._checks and self.has_parameter(p.name) and \
                    not self.describe_parameter(p.name).read_only:
                try:
                    self._checks[p.name](p.value)
                except BadInputError as exc:
                    return SetParametersResult(successful=False, reason=f"{p.name}: {exc}")
        return None

    def set_parameters(self, parameter_list: list[Parameter]) -> list[SetParametersResult]:
        return [self._refusal([p]) or super(ContractNode, self).set_parameters([p])[0] for p in parameter_list]

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        return self._refusal(parameter_list) or super().set_parameters_atomically(parameter_list)

    def _on_set_parameters(self, params: list[Any]) -> SetParametersResult:
        return self._refusal(params) or SetParametersResult(successful=True)

    # --- topics -------------------------------------------------------------------------------------

    def contract_publisher(self, topic: Topic) -> ContractPublisher:
        """Under replay (`remap_outputs`) the per-cycle outputs and /diagnostics go to /replay/..."""
        remapped = self._remap and (topic.per_cycle or topic is contract.DIAGNOSTICS)
        name = contract.replay_name(topic).lstrip("/") if remapped else topic.relative
        required = len(topic.consumers) + self._extra if topic.per_cycle else 0
        pub = ContractPublisher(self, topic, name, 0 if self._remap else required)
        self._contract_pubs.append(pub)
        return pub

    def subscribe(self, topic: Topic, callback: Callable[[Any], None], *, raw: bool = False) -> None:
        """`raw`: the callback gets the serialized CDR bytes (hybridpos.rawio decodes them), no message object."""
        self.create_subscription(topic_class(topic), topic.relative, self.guarded(callback), qos_profile(topic.qos),
                                 raw=raw)

    def finished(self, k: int) -> bool:
        """True once cycle k lies beyond the run's last cycle."""
        return self.last_cycle is not None and k > self.last_cycle

    @property
    def outputs_matched(self) -> bool:
        return all(p.matched for p in self._contract_pubs if p.topic.per_cycle)

    # --- lockstep and diagnostics -------------------------------------------------------------------

    def waiting_for(self) -> tuple[list[str], int]:
        """(topics missing, stamp awaited) for the watchdog; subclasses override."""
        return [], 0

    def done(self) -> bool:
        """The node has done the run's last cycle; subclasses override."""
        return False

    def _on_watchdog(self) -> None:
        now = time.monotonic()
        if self.done():
            self._end(now)
            return
        for pub in self._contract_pubs:
            pub.flush()
        if not self.outputs_matched:
            self.watchdog.pause()  # start-up has its own deadline; lockstep waiting starts once matched
        if not self.outputs_matched and now > self._startup_deadline_s:
            unmatched = [p.topic.name for p in self._contract_pubs if p.topic.per_cycle and not p.matched]
            raise LockstepError(f"{self.get_name()}: start-up timeout: no subscriber matched on "
                                f"{', '.join(unmatched)} within {self.config.timing.startup_timeout_s:g} s "
                                "(startup_timeout_s); is every node running in the same ROS_DOMAIN_ID?")
        if self.outputs_matched:
            self.watchdog.start(now)
        topics, stamp = self.waiting_for()
        self.watchdog.check(now, topics, stamp)

    def _end(self, now: float) -> None:
        """After the last cycle: exit 0 once every output is acknowledged (a reader that never acknowledges,
        say a viewer that hangs, is given lockstep_timeout_s)."""
        if self._done_since_s is None:
            self._done_since_s = now
        acknowledged = all([p.acknowledged() for p in self._contract_pubs])
        if acknowledged or now - self._done_since_s > self.config.timing.lockstep_timeout_s:
            if not acknowledged:
                self.get_logger().warning("some reader did not acknowledge the last messages; exiting anyway")
            self.stopped.set_result(None)

    def diagnose(self, stamp_ns: int, level: int, name: str, message: str, values: dict[str, str] | None = None,
                 *, force: bool = False) -> None:
        """Report one status through the node's StatusLog (rate-limited by stamp unless `force`)."""
        status = self.status_log.report(stamp_ns, level, name, message, values, force=force)
        if status is not None:
            self.publish_status(status)

    def publish_status(self, status: Diagnostic) -> None:
        """Publish one status (e.g. a fault status, hybridpos.diagnostics) as a DiagnosticArray, at once."""
        msg = DiagnosticArray()
        msg.header.stamp = to_time(status.stamp_ns)
        msg.status = [DiagnosticStatus(level=bytes([status.level]), name=status.name, message=status.message,
                                       hardware_id=self.get_name(),
                                       values=[KeyValue(key=k, value=v) for k, v in status.values.items()])]
        self._diag_pub.publish(msg)

    def fail(self, stamp_ns: int, error: HybridposError) -> None:
        """Report an error on /diagnostics and end the node (exit code from the error)."""
        self.diagnose(stamp_ns, ERROR, "error", str(error), force=True)
        raise error


def check_parameter(name: str, value: Any, default: Any, lo: float | None, hi: float | None,
                    choices: tuple[str, ...]) -> Any:
    """`value` as the type of `default` (an integer is a valid float), within [lo, hi] and `choices`."""
    kind = type(default)
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if type(value) is not kind:
        raise BadInputError(f"'{name}' must be of type {kind.__name__}, got {value!r}")
    if choices and value not in choices:
        raise BadInputError(f"'{name}' = {value!r} is not one of {', '.join(choices)}")
    if lo is not None and hi is not None and not lo <= value <= hi:
        raise BadInputError(f"'{name}' = {value!r} is out of range [{lo:g}, {hi:g}]")
    return value


SPIN_SLICE_S = 0.2


def _executor(node: ContractNode) -> Any:
    """rclpy's EventsExecutor (measured faster per message); HYBRIDPOS_EXECUTOR=single selects the
    SingleThreadedExecutor. Either way spins are bounded and callback errors come back via `stopped`:
    in rclpy 7.1 EventsExecutor.spin() swallows callback exceptions and misses SIGINT/SIGTERM. A node
    driven by a periodic timer (`timer_driven`) gets the SingleThreadedExecutor: measured, the
    EventsExecutor never ran a subscription callback while a busy timer was active."""
    if node.timer_driven or os.environ.get("HYBRIDPOS_EXECUTOR", "events") == "single":
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def spin_until_done(executor: Any, future: Future) -> None:
    """Spin in bounded slices until `future` completes or the context shuts down (SIGINT/SIGTERM).
    A signal can shut the context down inside a wait; rcl then raises RCLError, which here means 'stopped'."""
    while rclpy.ok() and not future.done():
        try:
            executor.spin_until_future_complete(future, timeout_sec=SPIN_SLICE_S)
        except RCLError:
            if rclpy.ok():
                raise
            return


def freeze_heap() -> None:
    """Move every object alive after start-up (numpy, scipy, MuJoCo, the config) out of the cyclic garbage
    collector's reach: measured, its passes over that heap took a quarter of compensator_node's CPU per cycle
    (perf, `hybridpos bench graph`); what the cycles allocate is still collected."""
    gc.collect()
    gc.freeze()


def run_node(node_class: type[ContractNode], args: list[str] | None = None) -> None:
    """The ROS 2 demos' main(): init, spin, clean shutdown; hybridpos errors exit with their code."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_class()
        executor = _executor(node)
        executor.add_node(node)
        freeze_heap()
        node.get_logger().info(f"started: pid {os.getpid()}, ROS_DOMAIN_ID {node.context.get_domain_id()}, "
                               + (f"last cycle {node.last_cycle}" if node.last_cycle is not None else "no last cycle"))
        spin_until_done(executor, node.stopped)
        if node.stopped.done() and node.stopped.result() is not None:
            raise node.stopped.result()
        if node.stopped.done():
            node.get_logger().info(f"finished: last cycle {node.last_cycle} done, every output acknowledged")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except HybridposError as exc:
        print(f"{node.get_name() if node else node_class.node_name}: error: {exc}", file=sys.stderr, flush=True)
        code = exc.exit_code
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)
