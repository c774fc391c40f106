"""The /diagnostics statuses of a node (DESIGN §4, §10), ROS-free: rate-limited by stamp, so both engines agree.

A node reports `Diagnostic` records through its `StatusLog`: one per status name every `EVERY_CYCLES` cycles of
stamp (≈ 10 Hz at 1 kHz), `force`d ones at once (errors, the last cycle, fault events). The nodes publish what
the log lets through as a DiagnosticArray of one status (hybridpos.nodebase); the batch engine keeps the same
records for its bag (hybridpos.bagexport), so /diagnostics is the same in both engines' bags.

A fault status (§10) has level WARN (bridged, absorbed) or ERROR (the input left out: degraded; the scanner: a
controlled stop), `name` = the detecting node and `values` signal, axis, kind (a guess where the detector cannot
tell) and test; no other status has a `kind` value.
"""

from __future__ import annotations

from hybridpos.contract import SIM
from hybridpos.recording import Diagnostic

EVERY_CYCLES = 100
OK, WARN, ERROR = 0, 1, 2
RUN_END = ("run", "last cycle published")  # sim_node's status at the run's last stamp: it closes the run
RUN_END_NAME = f"{SIM}: {RUN_END[0]}"
REALTIME = "realtime"  # sim_node's status of a realtime run: ERROR when it fell behind (sim_node.realtime)
REALTIME_NAME = f"{SIM}: {REALTIME}"


def fell_behind(status: Diagnostic) -> bool:
    """sim_node's verdict that a realtime run fell behind the wall clock by more than max_lag_cycles."""
    return status.name == REALTIME_NAME and status.level >= ERROR


def is_fault(status: Diagnostic) -> bool:
    """A fault status: WARN or ERROR with a `kind` value."""
    return status.level in (WARN, ERROR) and "kind" in status.values


class StatusLog:
    """The statuses of one node: `report` returns the record to publish, or None while rate-limited."""

    def __init__(self, node: str, control_period_ns: int) -> None:
        self.node = node
        self._every_ns = EVERY_CYCLES * control_period_ns
        self._last_ns: dict[str, int] = {}

    def report(self, stamp_ns: int, level: int, name: str, message: str, values: dict[str, str] | None = None,
               *, force: bool = False) -> Diagnostic | None:
        """Status `<node>: <name>` at stamp t_k, at most one per name every EVERY_CYCLES cycles unless `force`."""
        last = self._last_ns.get(name)
        if not force and last is not None and stamp_ns - last < self._every_ns:
            return None
        self._last_ns[name] = stamp_ns
        return Diagnostic(stamp_ns, self.node, level, f"{self.node}: {name}", message, dict(values or {}))

    def fault(self, stamp_ns: int, level: int, signal: str, axis: str, kind: str | None, message: str,
              test: str) -> Diagnostic:
        """A fault status (or, `kind` None, the end of one: a row back in the estimate), published at once."""
        values = {"signal": signal, "axis": axis, **({"kind": kind} if kind else {}), "test": test}
        return Diagnostic(stamp_ns, self.node, level, self.node, message, values)
