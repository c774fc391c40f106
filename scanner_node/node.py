"""scanner_node: realises the scanner command within its field and publishes the TCP at every fine time.

Cycle k: with /machine/tcp_true and /trajectory/setpoint stamped t_k and /scanner/command stamped t_k−1
(covering (t_k−1, t_k]; none at k = 0), it publishes /scanner/state, /tcp/actual and /tcp/error stamped t_k.
Saturation (time at the field limit and the number of entries into it, cumulative) goes to /diagnostics; a stuck
axis is a fault status and a controlled stop (exit 1).
"""

from __future__ import annotations

import time
from typing import Any

from hybridpos import contract
from hybridpos.errors import HybridposError
from hybridpos.lockstep import StampQueue
from hybridpos.nodebase import ContractNode, run_node
from hybridpos.rawio import FineReader, FineWriter, PvaReader, Vector3Writer, stamp_of
from scanner_node.scanner import Scanner, ScannerFault


class ScannerNode(ContractNode):
    node_name = contract.SCANNER

    def __init__(self, **node_options: Any) -> None:
        super().__init__(self.node_name, **node_options)
        self.scanner = Scanner(self.config)
        self._state = self.contract_publisher(contract.SCANNER_STATE)
        self._actual = self.contract_publisher(contract.TCP_ACTUAL)
        self._error = self.contract_publisher(contract.TCP_ERROR)
        self._vector_writer, self._fine_writer = Vector3Writer(self.frame_id), FineWriter(self.frame_id)
        self._fine_reader = FineReader()
        self._setpoint_reader, self._command_reader = PvaReader(contract.AXES), PvaReader(contract.SCANNER_JOINTS)
        inputs = (contract.TCP_TRUE, contract.SETPOINT, contract.SCANNER_COMMAND)
        self._queues: dict[str, StampQueue[bytes]] = {t.name: StampQueue(t.name, self.period_ns) for t in inputs}
        self.k = 0
        for topic in inputs:
            self.subscribe(topic, lambda data, name=topic.name: self._on_input(name, data), raw=True)

    def _needed(self, k: int) -> list[tuple[StampQueue, int]]:
        t_ns = contract.stamp_ns(k, self.period_ns)
        needed = [(self._queues[contract.TCP_TRUE.name], t_ns), (self._queues[contract.SETPOINT.name], t_ns)]
        if k > 0:
            needed.append((self._queues[contract.SCANNER_COMMAND.name], t_ns - self.period_ns))
        return needed

    def _on_input(self, name: str, data: bytes) -> None:
        self._queues[name].put(stamp_of(data), data)
        self.watchdog.progress(time.monotonic())
        while not self.finished(self.k) and all(q.has(t) for q, t in self._needed(self.k)):
            self._cycle(self.k)
            self.k += 1

    def _cycle(self, k: int) -> None:
        t_ns = contract.stamp_ns(k, self.period_ns)
        q = self._queues
        _, tcp_time_s, tcp_true_m = self._fine_reader.read(q[contract.TCP_TRUE.name].pop(t_ns))
        setpoint = self._setpoint_reader.read(q[contract.SETPOINT.name].pop(t_ns))
        command = (self._command_reader.read(q[contract.SCANNER_COMMAND.name].pop(t_ns - self.period_ns))
                   if k > 0 else None)
        try:
            out = self.scanner.step(command, tcp_time_s, tcp_true_m)
        except ScannerFault as exc:
            self.publish_status(exc.status(self.status_log))
            self.fail(t_ns, exc)
        except HybridposError as exc:
            self.fail(t_ns, exc)
        self._actual.publish(self._fine_writer.message(t_ns, tcp_time_s, out.tcp_actual_m))  # sim_node's bound lag
        self._state.publish(self._vector_writer.message(t_ns, out.state_m))
        self._error.publish(self._vector_writer.message(t_ns, out.tcp_actual_m[-1] - setpoint.start.p))
        for status in self.scanner.reports(out, t_ns, self.status_log):
            self.publish_status(status)

    def done(self) -> bool:
        return self.finished(self.k)

    def waiting_for(self) -> tuple[list[str], int]:
        if self.finished(self.k):
            return [], 0
        needed = self._needed(self.k)
        return [q.topic_name for q, t in needed if not q.has(t)], needed[0][1]


def main(args: list[str] | None = None) -> None:
    run_node(ScannerNode, args)


if __name__ == "__main__":
    main()
