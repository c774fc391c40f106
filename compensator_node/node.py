"""compensator_node: splits each setpoint into an axis command and a scanner command (DESIGN §5).

Cycle k: once the setpoint for [t_k, t_k+1] and every sensor topic stamped t_k are in (matched by exact
stamp), the strategy core runs and /machine/command and /scanner/command for [t_k, t_k+1] go out. This is
the only node on the lockstep's critical path besides sim_node. It never reads /machine/tcp_true.

Live parameters: a set of the strategy settings marked `live` (strategy.LIVE_SETTINGS) is validated by
StrategySettings with this machine's bounds (a refusal names the parameter and its range, the run goes on
unchanged) and applied at the next cycle boundary (registry.retune); the first cycle under the new values
carries a status "compensator_node: parameters" on /diagnostics with the values applied (the bag's record,
from which replay sets them again at the same cycle). The other parameters are read-only.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np
from rcl_interfaces.msg import SetParametersResult

from compensator_node.registry import STRATEGY_NAMES, make_strategy, retune, validate
from compensator_node.reports import cycle_reports
from compensator_node.strategy import (
    DEFAULTS,
    LIVE_SETTINGS,
    PARAMETERS_MESSAGE,
    PARAMETERS_STATUS,
    SETTING_SPECS,
    SensorFrame,
    StrategySettings,
    check_setting,
    live_values,
)
from hybridpos import contract
from hybridpos.diagnostics import OK
from hybridpos.errors import BadInputError, HybridposError
from hybridpos.lockstep import StampQueue, missing
from hybridpos.nodebase import ContractNode, run_node
from hybridpos.pva import PvaSegment
from hybridpos.rawio import ImuReader, JointStateReader, PvaReader, PvaWriter, stamp_of

ROS_SETTINGS = tuple(name for name in SETTING_SPECS if name != "schedule_y_m")  # a list parameter is awkward


class CompensatorNode(ContractNode):
    node_name = contract.COMPENSATOR

    def __init__(self, **node_options: Any) -> None:
        super().__init__(self.node_name, **node_options)
        self.settings = StrategySettings(**{name: self._declare_setting(name) for name in ROS_SETTINGS})
        self.strategy = make_strategy(self.settings, self.config)
        self._pending: StrategySettings | None = None  # accepted live settings, applied at the next cycle
        self._machine = self.contract_publisher(contract.MACHINE_COMMAND)
        self._scanner = self.contract_publisher(contract.SCANNER_COMMAND)
        self._machine_writer = PvaWriter(contract.AXES, self.frame_id)
        self._scanner_writer = PvaWriter(contract.SCANNER_JOINTS, self.frame_id)
        self._setpoint_reader, self._imu_reader = PvaReader(contract.AXES), ImuReader()
        self._scale_reader, self._current_reader = JointStateReader(contract.AXES), JointStateReader(contract.AXES)
        inputs = (contract.SETPOINT, *contract.SENSOR_TOPICS)
        self._queues: dict[str, StampQueue[bytes]] = {t.name: StampQueue(t.name, self.period_ns) for t in inputs}
        self.k = 0
        for topic in inputs:
            self.subscribe(topic, lambda data, name=topic.name: self._on_input(name, data), raw=True)

    def _declare_setting(self, name: str) -> Any:
        """A strategy setting as a ROS parameter: description and range from its SettingSpec."""
        spec = SETTING_SPECS[name]
        choices = STRATEGY_NAMES if name == "strategy" else spec.choices
        hi = 0.5 / self.period_s if name == "cutoff_frequency_hz" else spec.hi
        return self.declare(name, DEFAULTS[name], spec.description, lo=spec.lo, hi=hi, choices=choices,
                            check=lambda value: self._check_setting(name, value), live=spec.live)

    def _check_setting(self, name: str, value: Any) -> Any:
        """The StrategySettings check of one value, the Nyquist bound of this control period included."""
        value = check_setting(name, value)
        if name == "cutoff_frequency_hz":
            StrategySettings(cutoff_frequency_hz=value).check_for_period(self.period_s)
        return value

    def _on_set_parameters(self, params: list[Any]) -> SetParametersResult:
        """Validate a live change as a whole (StrategySettings, this machine's bounds); accepted, it waits for
        the next cycle boundary (`_apply_pending`)."""
        result = super()._on_set_parameters(params)
        live = {p.name: p.value for p in params if p.name in LIVE_SETTINGS}
        if not result.successful or not live or not hasattr(self, "strategy"):  # (declaration: not running yet)
            return result
        try:
            candidate = validate(dataclasses.replace(self._pending or self.settings, **live), self.config)
        except BadInputError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = candidate
        return result

    def _apply_pending(self, t_ns: int) -> None:
        """The accepted live settings from cycle t_k on, with their status stamped t_k (every live value)."""
        new, self._pending = self._pending, None
        self.strategy = retune(self.strategy, new, self.config)
        self.settings = new
        self.diagnose(t_ns, OK, PARAMETERS_STATUS, PARAMETERS_MESSAGE, live_values(new), force=True)

    def _frame(self, stamp_ns: int) -> SensorFrame:
        q = self._queues
        _, scale = self._scale_reader.read(q[contract.LINEAR_SCALE.name].pop(stamp_ns))
        _, acc = self._imu_reader.read(q[contract.ACCELEROMETER.name].pop(stamp_ns))
        _, current = self._current_reader.read(q[contract.DRIVE_CURRENT.name].pop(stamp_ns))
        return SensorFrame(stamp_ns, scale["position"], scale["velocity"], acc, current["effort"])

    def _on_input(self, name: str, data: bytes) -> None:
        self._queues[name].put(stamp_of(data), data)
        self.watchdog.progress(time.monotonic())
        q = self._queues
        while not self.finished(self.k):
            t_ns = contract.stamp_ns(self.k, self.period_ns)
            if missing(q.values(), t_ns):
                return
            if self._pending is not None:
                self._apply_pending(t_ns)
            setpoint = self._setpoint_reader.read(q[contract.SETPOINT.name].pop(t_ns))
            frame = self._frame(t_ns)
            try:
                axes, scanner = self.strategy.step(setpoint, frame)
            except HybridposError as exc:  # a strategy that cannot go on: scanner to zero, controlled stop
                self._scanner.publish(self._scanner_writer.message(PvaSegment.hold(t_ns, self.period_s, np.zeros(3))))
                self.fail(t_ns, exc)
            for status in cycle_reports(self.strategy, t_ns, self.status_log):  # fault statuses at once
                self.publish_status(status)
            self._machine.publish(self._machine_writer.message(axes))  # sim_node waits for this one
            self._scanner.publish(self._scanner_writer.message(scanner))
            self.k += 1

    def done(self) -> bool:
        return self.finished(self.k)

    def waiting_for(self) -> tuple[list[str], int]:
        if self.finished(self.k):
            return [], 0
        t_ns = contract.stamp_ns(self.k, self.period_ns)
        return missing(self._queues.values(), t_ns), t_ns


def main(args: list[str] | None = None) -> None:
    run_node(CompensatorNode, args)


if __name__ == "__main__":
    main()
