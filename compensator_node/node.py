"""compensator_node: splits each setpoint into an axis command and a scanner command (DESIGN §5).

Cycle k: once the setpoint for [t_k, t_k+1] and every sensor topic stamped t_k are in (matched by exact
stamp), the strategy core runs and /machine/command and /scanner/command for [t_k, t_k+1] go out. This is
the only node on the lockstep's critical path besides sim_node. It never reads /machine/tcp_true.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from compensator_node.strategies import STRATEGIES, SensorFrame, StrategySettings, make_strategy
from hybridpos import contract
from hybridpos.errors import HybridposError
from hybridpos.lockstep import StampQueue, missing
from hybridpos.nodebase import ContractNode, run_node
from hybridpos.pva import PvaSegment
from hybridpos.rosio import from_time, msg_to_pva, pva_to_msg


def _frame(stamp_ns: int, scale: object, imu: object, current: object) -> SensorFrame:
    acc = imu.linear_acceleration
    return SensorFrame(stamp_ns, np.array(scale.position), np.array(scale.velocity), np.array([acc.x, acc.y, acc.z]),
                       np.array(current.effort))


class CompensatorNode(ContractNode):
    def __init__(self, **node_options: Any) -> None:
        super().__init__(contract.COMPENSATOR, **node_options)
        defaults = StrategySettings()
        self.settings = StrategySettings(
            strategy=self.declare("strategy", defaults.strategy, "compensation strategy", choices=STRATEGIES),
            filter_order=self.declare("filter_order", defaults.filter_order, "frequency_split low-pass order",
                                      lo=1, hi=2),
            cutoff_frequency_hz=self.declare("cutoff_frequency_hz", defaults.cutoff_frequency_hz,
                                             "frequency_split low-pass cut-off, Hz", lo=0.01, hi=1000.0),
            model_dir=self.declare("model_dir", defaults.model_dir, "Kalman model directory; empty = the cache "
                                   "of this plant configuration"),
            max_hold_cycles=self.declare("max_hold_cycles", defaults.max_hold_cycles, "Kalman: cycles a "
                                         "non-finite sensor value is bridged by the prediction", lo=0, hi=1000),
            scanner_precompensation=self.declare("scanner_precompensation", defaults.scanner_precompensation,
                                                 "scanner command through the inverse of the dynamic scanner "
                                                 "model (needs scanner.mode dynamic)"),
            schedule_mode=self.declare("schedule_mode", defaults.schedule_mode, "scheduled Kalman: blend the "
                                       "models on the measured y, or switch to the nearest", choices=("blend", "switch")),
            timing_file=self.declare("timing_file", defaults.timing_file, "scheduled Kalman: sensor timing "
                                     "identified now (YAML); empty = as when the models were made"))
        self.strategy = make_strategy(self.settings, self.config)
        self._machine = self.contract_publisher(contract.MACHINE_COMMAND)
        self._scanner = self.contract_publisher(contract.SCANNER_COMMAND)
        inputs = (contract.SETPOINT, *contract.SENSOR_TOPICS)
        self._queues = {t.name: StampQueue(t.name, self.period_ns) for t in inputs}
        self.k = 0
        for topic in inputs:
            self.subscribe(topic, lambda msg, name=topic.name: self._on_input(name, msg))

    def _on_input(self, name: str, msg: object) -> None:
        stamp_ns = from_time(msg.header.stamp)
        self._queues[name].put(stamp_ns, msg)
        self.watchdog.progress(time.monotonic())
        q = self._queues
        while not self.finished(self.k):
            t_ns = contract.stamp_ns(self.k, self.period_ns)
            if missing(q.values(), t_ns):
                return
            setpoint = msg_to_pva(q[contract.SETPOINT.name].pop(t_ns))
            frame = _frame(t_ns, q[contract.LINEAR_SCALE.name].pop(t_ns), q[contract.ACCELEROMETER.name].pop(t_ns),
                           q[contract.DRIVE_CURRENT.name].pop(t_ns))
            try:
                axes, scanner = self.strategy.step(setpoint, frame)
            except HybridposError as exc:  # e.g. a sensor not finite beyond max_hold_cycles
                self._scanner.publish(pva_to_msg(PvaSegment.hold(t_ns, self.period_s, np.zeros(3)),
                                                 contract.SCANNER_JOINTS))
                self.fail(t_ns, exc)
            self._machine.publish(pva_to_msg(axes, contract.AXES))
            self._scanner.publish(pva_to_msg(scanner, contract.SCANNER_JOINTS))
            if self.strategy.status != "ok":
                self.diagnose(t_ns, 1, "estimator", self.strategy.status)
            self.k += 1

    def waiting_for(self) -> tuple[list[str], int]:
        if self.finished(self.k):
            return [], 0
        t_ns = contract.stamp_ns(self.k, self.period_ns)
        return missing(self._queues.values(), t_ns), t_ns


def main(args: list[str] | None = None) -> None:
    run_node(CompensatorNode, args)


if __name__ == "__main__":
    main()
