"""Lockstep bookkeeping (DESIGN §3), ROS-free: exact-stamp matching, contiguity checks, timeouts.

Each consumer keeps one `StampQueue` per input topic. Messages are matched by exact integer stamp, never by
arrival; a stamp that is not the next one on the grid is a gap (or a duplicate) and an error. A `Watchdog`
measures how long the consumer has waited for the stamp it needs (wall time passed in explicitly).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Generic, TypeVar

from hybridpos.contract import ns_to_seconds
from hybridpos.errors import LockstepError

T = TypeVar("T")


class StampQueue(Generic[T]):
    """Messages of one topic by stamp; stamps must arrive contiguously: first, first + step, ..."""

    def __init__(self, topic_name: str, step_ns: int, first_stamp_ns: int = 0) -> None:
        self.topic_name = topic_name
        self.step_ns = step_ns
        self.next_stamp_ns = first_stamp_ns  # the stamp the next message must carry
        self._items: dict[int, T] = {}

    def put(self, stamp_ns: int, item: T) -> None:
        if stamp_ns != self.next_stamp_ns:
            kind = "duplicate or out-of-order" if stamp_ns < self.next_stamp_ns else "gap"
            raise LockstepError(
                f"{kind} on {self.topic_name}: got stamp {stamp_ns} ns ({ns_to_seconds(stamp_ns):.6f} s), "
                f"expected {self.next_stamp_ns} ns ({ns_to_seconds(self.next_stamp_ns):.6f} s)")
        self._items[stamp_ns] = item
        self.next_stamp_ns += self.step_ns

    def has(self, stamp_ns: int) -> bool:
        return stamp_ns in self._items

    def pop(self, stamp_ns: int) -> T:
        return self._items.pop(stamp_ns)

    def pop_through(self, stamp_ns: int) -> T:
        """The item at `stamp_ns`, dropping older ones (for topics consumed at a coarser rate)."""
        for old in [s for s in self._items if s < stamp_ns]:
            del self._items[old]
        return self._items.pop(stamp_ns)

    def __len__(self) -> int:
        return len(self._items)


def missing(queues: Iterable[StampQueue], stamp_ns: int) -> list[str]:
    """Names of the topics whose message stamped `stamp_ns` has not arrived."""
    return [q.topic_name for q in queues if not q.has(stamp_ns)]


class Watchdog:
    """Raises LockstepError when the awaited stamp has not come within `timeout_s` of the last progress; for the
    first stamp (t_0) the limit is `first_timeout_s` (start-up: a node may still be reading a long program)."""

    def __init__(self, timeout_s: float, first_timeout_s: float | None = None) -> None:
        self.timeout_s = timeout_s
        self.first_timeout_s = timeout_s if first_timeout_s is None else first_timeout_s
        self._first_name = "lockstep_timeout_s" if first_timeout_s is None else "startup_timeout_s"
        self._since_s: float | None = None
        self._started = False

    def progress(self, now_s: float) -> None:
        self._since_s, self._started = now_s, True

    def start(self, now_s: float) -> None:
        """Start-up is complete: wait from now on if nothing has come yet (a node that never receives its
        first input times out as well)."""
        if not self._started:
            self.progress(now_s)

    def pause(self) -> None:
        """Stop waiting (before start-up is complete or after the last stamp)."""
        self._since_s = None

    def check(self, now_s: float, waiting_for: list[str], stamp_ns: int) -> None:
        first = stamp_ns == 0
        timeout_s = self.first_timeout_s if first else self.timeout_s
        if self._since_s is None or not waiting_for or now_s - self._since_s <= timeout_s:
            return
        raise LockstepError(
            f"lockstep timeout: no message stamped {stamp_ns} ns ({ns_to_seconds(stamp_ns):.6f} s) on "
            f"{', '.join(waiting_for)} within {timeout_s:g} s ({self._first_name if first else 'lockstep_timeout_s'}"
            "); the publishing node is stuck or has died — see its log")
