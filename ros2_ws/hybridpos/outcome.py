"""The outcome of a run (DESIGN §10), ROS-free: completed, degraded or failed, from its /diagnostics.

- failed: the run did not reach its last stamp (a controlled stop, a crashed node, an interrupt);
- degraded: it did, and a fault status of level ERROR says an input was left out (the run finished in a fallback),
  or sim_node's realtime status says the run fell behind the wall clock by more than max_lag_cycles;
- completed: it did, with no such status (faults bridged within max_hold_cycles or absorbed are WARN).
The recorder (ROS engine) and the batch engine write it into the bag's metadata (`outcome`, `outcome_message`);
scoring computes it again from the bag, with the same function.
"""

from __future__ import annotations

from collections.abc import Iterable

from hybridpos.diagnostics import ERROR, fell_behind, is_fault
from hybridpos.recording import Diagnostic

OUTCOMES = ("completed", "degraded", "failed")
OUTCOME_KEY = "outcome"
OUTCOME_MESSAGE_KEY = "outcome_message"


def run_outcome(statuses: Iterable[Diagnostic], reached_end: bool) -> tuple[str, str]:
    """(outcome, message): the message names the first error (failed) or the first fault left out (degraded)."""
    ordered = sorted(statuses, key=lambda d: d.stamp_ns)
    if not reached_end:
        errors = ([d for d in ordered if d.level >= ERROR and not is_fault(d) and not fell_behind(d)]
                  or [d for d in ordered if is_fault(d)])
        if not errors:
            return "failed", "the run did not reach its last stamp"
        return "failed", f"{errors[0].name} at {errors[0].stamp_ns} ns: {errors[0].message}"
    left_out = [d for d in ordered if is_fault(d) and d.level >= ERROR]
    if left_out:
        d = left_out[0]
        return "degraded", (f"{d.values['signal']} {d.values['axis']} {d.values['kind']} detected at {d.stamp_ns} ns "
                            f"by {d.node}: {d.message}")
    behind = [d for d in ordered if fell_behind(d)]
    if behind:
        return "degraded", f"{behind[-1].name}: {behind[-1].message}"  # the last one has the whole run's figures
    return "completed", ""
