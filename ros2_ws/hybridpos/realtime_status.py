"""What a realtime run's bag says about keeping up: sim_node's final `realtime` status (sim_node.realtime)."""

from __future__ import annotations

from hybridpos.diagnostics import ERROR, REALTIME_NAME
from hybridpos.recording import Diagnostic, Recording

FELL_BEHIND_LEVEL = ERROR  # the lag exceeded max_lag_cycles (the run's outcome is then degraded)


def realtime_status(recording: Recording) -> Diagnostic | None:
    """The latest realtime status of sim_node in the bag (the last one is the run's verdict); None for a
    lockstep run."""
    found = [d for d in recording.diagnostics if d.name == REALTIME_NAME]
    return found[-1] if found else None
