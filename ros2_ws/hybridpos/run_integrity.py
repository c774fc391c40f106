"""Is a recorded run whole, how did it end, which faults did it detect (DESIGN §9, §10)? ROS-free.

- `run_complete`: the bag was not cut and every per-cycle series reaches the run's last stamp as planned
  (metadata `end_stamp_ns`, written by both engines); a bag without that entry cannot show it is complete.
- `outcome`: hybridpos.outcome.run_outcome on the recorded /diagnostics and `run_complete`.
- Detected faults: the fault statuses (hybridpos.diagnostics.is_fault). An injected fault (the attached
  configuration's `faults`) counts as detected by the first fault status at or after its start with the same
  signal and axis; its latency is that status' stamp − start_s.
"""

from __future__ import annotations

from dataclasses import dataclass

from hybridpos.bagwriter import END_STAMP_KEY
from hybridpos.config import config_from_dict, parse_yaml
from hybridpos.contract import NS_PER_S, seconds_to_ns
from hybridpos.diagnostics import is_fault
from hybridpos.outcome import run_outcome
from hybridpos.recording import Recording


@dataclass(frozen=True)
class DetectedFault:
    """One fault status: who saw what when."""

    node: str
    signal: str
    axis: str
    kind: str
    level: int  # 1 WARN (bridged or absorbed), 2 ERROR (left out: degraded; scanner: stop)
    stamp_s: float
    message: str


@dataclass(frozen=True)
class InjectedFault:
    """One fault of the scenario and what became of it."""

    signal: str
    axis: str
    kind: str
    value: float | None
    start_s: float
    duration_s: float | None
    detected: bool
    latency_s: float | None  # first matching fault status − start_s


@dataclass(frozen=True)
class RunIntegrity:
    run_complete: bool
    incomplete_reason: str  # "" when complete
    end_stamp_s: float | None  # the last stamp as planned
    last_stamp_s: float | None  # the last stamp every per-cycle series reaches
    outcome: str
    outcome_message: str
    faults: tuple[DetectedFault, ...]
    faults_injected: tuple[InjectedFault, ...]


def _incomplete_reason(cut: bool, end_ns: int | None, last_ns: int | None) -> str:
    if cut:
        return "the bag was cut (its recorder was killed): recovered up to its last complete chunk"
    if end_ns is None:
        return f"the bag does not say where the run ends (no {END_STAMP_KEY} metadata)"
    if last_ns is None or last_ns < end_ns:
        reached = "no complete cycle" if last_ns is None else f"{last_ns / NS_PER_S:.4f} s"
        return f"the recording ends at {reached} of {end_ns / NS_PER_S:.4f} s: the program did not reach its end"
    return ""


def _last_common_stamp_ns(recording: Recording) -> int | None:
    """The last stamp that every per-cycle series of the recording reaches."""
    r = recording
    series = (r.setpoint.stamps_ns, r.machine_command.stamps_ns, r.scanner_command.stamps_ns,
              r.scale_position.stamps_ns, r.specific_force.stamps_ns, r.drive_current.stamps_ns,
              r.scanner_state.stamps_ns, r.tcp_error.stamps_ns)
    if any(len(s) == 0 for s in series):
        return None
    return int(min(int(s.max()) for s in series))


def run_integrity(recording: Recording) -> RunIntegrity:
    """Completeness, outcome and faults of one recorded run (module docstring)."""
    end_text = recording.metadata.get(END_STAMP_KEY, "")
    end_ns = int(end_text) if end_text.isdigit() else None
    last_ns = _last_common_stamp_ns(recording)
    reason = _incomplete_reason(recording.cut, end_ns, last_ns)
    outcome, why = run_outcome(recording.diagnostics, not reason)
    statuses = [d for d in recording.diagnostics if is_fault(d)]
    detected = tuple(DetectedFault(d.node, d.values["signal"], d.values["axis"], d.values["kind"], d.level,
                                   d.stamp_ns / NS_PER_S, d.message) for d in statuses)
    injected = []
    config = (config_from_dict(parse_yaml(recording.config_yaml), "attached configuration")
              if recording.config_yaml else None)
    for f in config.faults if config else ():
        start_ns = seconds_to_ns(f.start_s)
        hits = [d for d in statuses if d.values["signal"] == f.signal and d.values["axis"] == f.axis
                and d.stamp_ns >= start_ns]
        injected.append(InjectedFault(f.signal, f.axis, f.kind, f.value, f.start_s, f.duration_s, bool(hits),
                                      (hits[0].stamp_ns - start_ns) / NS_PER_S if hits else None))
    return RunIntegrity(not reason, reason, None if end_ns is None else end_ns / NS_PER_S,
                        None if last_ns is None else last_ns / NS_PER_S, outcome, why, detected, tuple(injected))
