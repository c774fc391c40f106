"""Faults in the ROS graph: a stuck scanner axis stops the graph as it stops the batch engine, with the
same /diagnostics; a node frozen (SIGSTOP) below lockstep_timeout_s is waited for, above it the graph stops and
the message names the frozen node. Test fixtures of the ROS engine, not scenario keys."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

from compensator_node.strategy import StrategySettings
from hybridpos import contract, engine
from hybridpos.bagio import load_recording, open_bag, stamp_gaps
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.errors import RunFailed
from hybridpos.model_cache import ensure_models
from hybridpos.rosengine import run_ros
from hybridpos.scoring import score_recording
from tests.graph.test_graph import _child_pids

MOUSEHOLE = PROGRAM_DIR / "mousehole.ngc"
SPLIT = StrategySettings("frequency_split")  # moves the scanner, needs no model
STUCK = {"faults": [{"signal": "scanner", "axis": "x", "kind": "stuck", "start_s": 0.55}]}
STARTUP_S = 15.0  # the first stamp: every node is running and matched when it starts counting
TIMEOUT_S = 6.0  # short, but above the start-up of the first setpoint on a loaded machine (measured > 2 s)


def _sorted(statuses: tuple) -> list:  # type: ignore[type-arg]
    return sorted(statuses, key=lambda d: (d.stamp_ns, d.name, d.message))


def test_a_stuck_scanner_axis_stops_the_graph_with_the_batch_engines_statuses(tmp_path: Path) -> None:
    config = load_config(overrides=STUCK)
    with pytest.raises(engine.StoppedRun) as stopped:
        engine.run(MOUSEHOLE, SPLIT, config)
    batch = stopped.value.result.recording
    bag = tmp_path / "stuck.mcap"
    with pytest.raises(RunFailed, match=r"scanner_node exited with code 1(.|\n)*scanner axis scan_x stuck at "
                                        r"(.|\n)*cycle stamped 551000000 ns\); controlled stop"):
        run_ros(MOUSEHOLE, SPLIT, config, bag_path=bag)
    info = open_bag(bag)
    assert not info.cut and info.metadata["outcome"] == "failed"
    ros = load_recording(bag)
    assert _sorted(ros.diagnostics) == _sorted(batch.diagnostics)  # the fault status and the node's error
    fault = next(d for d in ros.diagnostics if d.values.get("kind") == "stuck")
    assert (fault.name, fault.level, fault.values["signal"], fault.stamp_ns) == ("scanner_node", 2, "scanner",
                                                                                551_000_000)
    for topic in contract.PER_CYCLE_TOPICS:  # nothing lost: every cycle from 0 up to where each topic stopped
        stamps = info.topics[topic.name].stamps_ns
        assert stamps.min() == 0 and stamp_gaps(stamps, ros.control_period_ns) == [], topic.name
    assert info.topics[contract.SCANNER_STATE.name].count == len(batch.scanner_state.stamps_ns) == 551
    score = score_recording(ros)
    assert (score.run_complete, score.outcome) == (False, "failed")
    assert [(f.signal, f.detected, f.latency_s) for f in score.faults_injected] == [("scanner", True, 0.001)]


def _freeze_during_run(tmp_path: Path, freeze_s: float | None) -> tuple[dict[str, object], Path]:
    """Run the mousehole, SIGSTOP compensator_node once the run is under way, SIGCONT after `freeze_s`
    (None: never)."""
    config = load_config(overrides={"timing": {"lockstep_timeout_s": TIMEOUT_S}})
    bag = tmp_path / "frozen.mcap"
    outcome: dict[str, object] = {}

    def target() -> None:
        try:
            run_ros(MOUSEHOLE, SPLIT, config, bag_path=bag)
            outcome["ok"] = True
        except RunFailed as exc:
            outcome["error"] = exc

    thread = threading.Thread(target=target)
    thread.start()
    deadline = time.monotonic() + 90
    while not (bag.exists() and bag.stat().st_size > 50_000):  # the run is under way
        assert time.monotonic() < deadline and thread.is_alive(), "the run did not start"
        time.sleep(0.05)
    (pid,) = _child_pids(contract.COMPENSATOR)
    os.kill(pid, signal.SIGSTOP)
    if freeze_s is not None:
        time.sleep(freeze_s)  # the fault itself: frozen for freeze_s
        os.kill(pid, signal.SIGCONT)
    thread.join(timeout=120)
    assert not thread.is_alive(), "the run hung"
    return outcome, bag


@pytest.mark.slow  # 20 s: the beyond-timeout case stays in CI
def test_a_node_frozen_below_the_lockstep_timeout_is_waited_for(tmp_path: Path) -> None:
    outcome, bag = _freeze_during_run(tmp_path, TIMEOUT_S / 3)
    assert outcome == {"ok": True}
    assert score_recording(load_recording(bag)).run_complete


def test_a_node_frozen_beyond_the_lockstep_timeout_stops_the_graph_naming_it(tmp_path: Path) -> None:
    outcome, bag = _freeze_during_run(tmp_path, None)
    message = str(outcome["error"])
    assert "compensator_node is frozen (process stopped, state T" in message
    assert "lockstep timeout: no message stamped" in message  # the starved node's own message, in its log tail
    assert not any(_child_pids(name) for name in (*contract.NODES, "hybridpos_recorder"))
    info = open_bag(bag)
    assert not info.cut and info.metadata["outcome"] == "failed"


def test_the_estimators_fault_statuses_reach_replay_diagnostics(tmp_path: Path) -> None:
    """They went to /diagnostics during a replay, where the replay does not listen."""
    from hybridpos import cdrread
    from hybridpos.bagexport import write_bag
    from hybridpos.model_cache import ensure_models
    from hybridpos.replay import replay

    config = load_config(overrides={"faults": [{"signal": "linear_scale", "axis": "x", "kind": "nan",
                                                "start_s": 0.55, "duration_s": 0.02}]})
    ensure_models(config, "kalman_acc")
    batch = engine.run(MOUSEHOLE, StrategySettings("kalman_acc"), config).recording
    bag = tmp_path / "nan.mcap"
    write_bag(batch, bag, program_file=MOUSEHOLE, config=config)
    result = replay(bag, contract.COMPENSATOR, out_path=tmp_path / "replayed.mcap")
    replayed = [(s.stamp_ns, s.level, s.name, s.message, s.values) for data in
                open_bag(result.out_path).messages[contract.replay_name(contract.DIAGNOSTICS)].data
                for s in cdrread.diagnostic_array(data)]
    recorded = [(d.stamp_ns, d.level, d.name, d.message, d.values) for d in batch.diagnostics
                if d.node == contract.COMPENSATOR]
    assert [r[2:] for r in recorded if "kind" in r[4]] == [  # bridged (WARN), then left out (ERROR)
        ("compensator_node", "linear_scale x: not finite: bridged by the prediction",
         {"signal": "linear_scale", "axis": "x", "kind": "nan", "test": "non-finite"}),
        ("compensator_node", "linear_scale x: not finite for 6 cycles (max_hold_cycles = 5): left out of the "
                             "estimate until it is finite again",
         {"signal": "linear_scale", "axis": "x", "kind": "nan", "test": "non-finite"})]
    assert sorted(replayed, key=str) == sorted(recorded, key=str)


# Slow tier only, for now: in full runs (after the replay test in the same pytest process) this graph hung in
# 4 of 6 tries this session: no node's watchdog fired and the launcher ended it at its deadline (266 s); alone
# it passes in 14-29 s. Cause not found (not the DDS environment replay() sets): an open bug.
@pytest.mark.slow
def test_a_topic_arriving_cycles_late_stops_the_lockstep_naming_topic_and_stamp(tmp_path: Path) -> None:
    """Transport fault: /machine/accelerometer relayed 3 messages late (tests/graph/late_relay.py)."""
    import sys

    config = load_config(overrides={"timing": {"lockstep_timeout_s": TIMEOUT_S, "startup_timeout_s": STARTUP_S}})
    source = "/late/accelerometer"
    bag = tmp_path / "late.mcap"
    relay = [sys.executable, "-m", "tests.graph.late_relay", contract.ACCELEROMETER.name, source, "3"]
    started = time.monotonic()
    # the first node whose watchdog fires is named (downstream ones starve as well): no hang, a stamp, exit 1
    # (a node starved of its first stamp waits startup_timeout_s, one starved later lockstep_timeout_s)
    with pytest.raises(RunFailed, match=r"exited with code 1 before the run ended(.|\n)*lockstep timeout: no "
                                        rf"message stamped \d+ ns .* within ({TIMEOUT_S:g}|{STARTUP_S:g}) s"):
        run_ros(MOUSEHOLE, SPLIT, config, bag_path=bag, helpers={"late_relay": relay},
                node_args={contract.SIM: ["-r", f"{contract.ACCELEROMETER.name}:={source}"]})
    assert time.monotonic() - started < 120  # no hang
    info = open_bag(bag)
    assert not info.cut and info.metadata["outcome"] == "failed"
    assert info.topics[contract.ACCELEROMETER.name].count == 0  # held back by the relay


def test_a_run_without_a_bag_still_reports_its_outcome() -> None:
    """No bag, no score: the recorder's outcome says the run finished degraded (a stuck accelerometer left out),
    as the bag's metadata would."""
    config = load_config(overrides={"faults": [{"signal": "accelerometer", "axis": "x", "kind": "stuck",
                                                "start_s": 0.55}]})
    ensure_models(config, "kalman_acc")
    run = run_ros(MOUSEHOLE, StrategySettings("kalman_acc"), config, bag_path=None)
    assert run.outcome is not None and run.outcome[0] == "degraded"
    assert run.outcome[1].startswith("accelerometer x stuck detected at 5")
