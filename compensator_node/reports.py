"""What compensator_node reports on /diagnostics each cycle (DESIGN §4, §10), ROS-free: the node and the batch
engine call the same function, so both engines' bags hold the same statuses.

- every fault the strategy detected, at once (hybridpos.diagnostics fault status);
- `estimator` (WARN, rate-limited) while a measurement is left out of the estimate;
- `model_health` (rate-limited): the mean normalised innovation per measurement, OK while at most 1 (the filter
  and its model-error allowance explain the innovations), WARN above. Model mismatch is reported here, never as
  a fault.
"""

from __future__ import annotations

from compensator_node.strategy import Strategy
from hybridpos.diagnostics import OK, WARN, StatusLog
from hybridpos.recording import Diagnostic


def cycle_reports(strategy: Strategy, stamp_ns: int, log: StatusLog) -> list[Diagnostic]:
    """The statuses of cycle k (stamp t_k), to publish in this order."""
    out: list[Diagnostic | None] = [log.fault(e.stamp_ns, e.level, e.signal, e.axis, e.kind, e.message, e.test)
                                    for e in strategy.take_events()]
    if strategy.status != "ok":
        out.append(log.report(stamp_ns, WARN, "estimator", strategy.status))
    health = strategy.health()
    if health:
        worst = max(health, key=lambda k: health[k])
        out.append(log.report(stamp_ns, WARN if health[worst] > 1.0 else OK, "model_health",
                              f"mean normalised innovation (1: as the filter with its model-error allowance "
                              f"expects): largest {health[worst]:.3g} on {worst}",
                              {k: f"{v:.4g}" for k, v in health.items()}))
    return [d for d in out if d is not None]
