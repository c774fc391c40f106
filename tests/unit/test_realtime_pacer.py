"""Realtime mode's bookkeeping (sim_node.realtime): due times, deadline misses, lag, the verdict, and the outcome
of a run that fell behind (degraded, never a clean result)."""

from __future__ import annotations

from hybridpos.diagnostics import ERROR, OK, REALTIME_NAME, WARN
from hybridpos.outcome import run_outcome
from hybridpos.recording import Diagnostic
from sim_node.realtime import RealtimePacer

T = 1e-3


def test_nothing_is_due_before_the_loop_closes_then_cycle_k_at_start_plus_k_periods() -> None:
    pacer = RealtimePacer(T, max_lag_cycles=2)
    assert not pacer.due(1, 100.0)
    pacer.start(10.0)
    assert not pacer.due(1, 10.0009) and pacer.due(1, 10.001) and not pacer.due(3, 10.0025)


def test_a_run_that_keeps_up_is_ok_and_says_so() -> None:
    pacer = RealtimePacer(T, max_lag_cycles=2)
    pacer.start(0.0)
    for k in range(1, 101):
        pacer.record(k, k * T + 2e-4, command_on_time=True)
    assert pacer.verdict()[0] == OK and not pacer.fell_behind
    summary = pacer.summary()
    assert summary["cycles"] == "100" and summary["deadline_misses"] == "0" and summary["max_lag_cycles_seen"] == "0"
    assert float(summary["late_p50_ms"]) == float(summary["late_max_ms"]) == 0.2


def test_held_commands_are_misses_and_a_lag_beyond_max_lag_cycles_is_an_error() -> None:
    pacer = RealtimePacer(T, max_lag_cycles=2)
    pacer.start(0.0)
    pacer.record(1, 1 * T, command_on_time=False)
    assert pacer.verdict() == (WARN, "1 of 1 commands missed their deadline (held)")
    pacer.record(2, 2 * T + 2.5e-3, command_on_time=True)  # 2 cycles late: still within max_lag_cycles
    assert pacer.lag_cycles == 2 and pacer.verdict()[0] == WARN
    pacer.record(3, 3 * T + 3.2e-3, command_on_time=True)
    level, message = pacer.verdict()
    assert level == ERROR and pacer.fell_behind
    assert message.startswith("fell behind the wall clock: lag up to 3 cycles > max_lag_cycles 2")
    pacer.record(4, 4 * T, command_on_time=True)  # caught up again: the run still fell behind once
    assert pacer.lag_cycles == 0 and pacer.verdict()[0] == ERROR


def _status(pacer: RealtimePacer) -> Diagnostic:
    level, message = pacer.verdict()
    return Diagnostic(pacer.cycles * 1_000_000, "sim_node", level, REALTIME_NAME, message, pacer.summary())


def test_the_outcome_of_a_realtime_run_that_fell_behind_is_degraded() -> None:
    pacer = RealtimePacer(T, max_lag_cycles=2)
    pacer.start(0.0)
    pacer.record(1, 1 * T + 2e-4, command_on_time=False)
    missed = _status(pacer)
    assert run_outcome([missed], True) == ("completed", "")  # misses within the lag bound: reported, not degraded
    pacer.record(2, 2 * T + 5.5e-3, command_on_time=False)
    outcome, message = run_outcome([missed, _status(pacer)], True)
    assert outcome == "degraded"
    assert message.startswith("sim_node: realtime: fell behind the wall clock: lag up to 5 cycles")
    assert run_outcome([_status(pacer)], False) == ("failed", "the run did not reach its last stamp")
