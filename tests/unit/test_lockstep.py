"""Exact-stamp matching, contiguity and timeouts (DESIGN §3)."""

import pytest

from hybridpos.errors import LockstepError
from hybridpos.lockstep import StampQueue, Watchdog, missing

P = 1_000_000


def test_queue_matches_by_exact_stamp() -> None:
    q: StampQueue[str] = StampQueue("/a", P)
    q.put(0, "m0")
    q.put(P, "m1")
    assert q.has(P) and not q.has(2 * P)
    assert q.pop(0) == "m0"
    assert missing([q], 2 * P) == ["/a"]


def test_gap_is_an_error_naming_topic_and_stamps() -> None:
    q: StampQueue[str] = StampQueue("/machine/command", P)
    q.put(0, "m0")
    with pytest.raises(LockstepError, match=r"gap on /machine/command: got stamp 2000000 ns .* expected 1000000"):
        q.put(2 * P, "m2")


def test_duplicate_is_an_error() -> None:
    q: StampQueue[str] = StampQueue("/a", P)
    q.put(0, "m0")
    with pytest.raises(LockstepError, match="duplicate or out-of-order on /a"):
        q.put(0, "again")


def test_watchdog_fires_only_after_the_timeout_while_waiting() -> None:
    w = Watchdog(timeout_s=2.0)
    w.check(100.0, ["/a"], 0)  # never progressed: start-up is not its business
    w.progress(10.0)
    w.check(11.9, ["/a"], 5 * P)
    w.check(20.0, [], 5 * P)  # nothing awaited
    with pytest.raises(LockstepError, match=r"no message stamped 5000000 ns \(0.005000 s\) on /a within 2 s"):
        w.check(12.1, ["/a"], 5 * P)


def test_watchdog_gives_the_first_stamp_the_start_up_timeout() -> None:
    w = Watchdog(timeout_s=2.0, first_timeout_s=60.0)
    w.progress(10.0)
    w.check(69.9, ["/trajectory/setpoint"], 0)  # t_0: the trajectory node may still be reading a long program
    with pytest.raises(LockstepError, match=r"stamped 0 ns .* within 60 s \(startup_timeout_s\)"):
        w.check(70.1, ["/trajectory/setpoint"], 0)
    with pytest.raises(LockstepError, match=r"within 2 s \(lockstep_timeout_s\)"):
        w.check(12.1, ["/trajectory/setpoint"], P)


def test_a_watchdog_started_at_the_end_of_start_up_fires_though_nothing_ever_came() -> None:
    w = Watchdog(timeout_s=2.0, first_timeout_s=60.0)
    w.start(10.0)  # every output matched: from now on the node waits (it had hung when no input ever came)
    w.check(69.9, ["/machine/accelerometer"], 0)
    with pytest.raises(LockstepError, match=r"stamped 0 ns .* within 60 s"):
        w.check(70.1, ["/machine/accelerometer"], 0)
    w.progress(80.0)
    w.start(200.0)  # only the first start counts: later progress is the inputs' business
    with pytest.raises(LockstepError, match=r"within 2 s"):
        w.check(82.1, ["/machine/accelerometer"], P)
