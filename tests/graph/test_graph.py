"""The whole graph headless, as processes: lockstep, recording, both engines agree, crashes stop cleanly."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from compensator_node.strategy import StrategySettings
from hybridpos import contract, engine
from hybridpos.bagio import load_recording, open_bag
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.errors import RunFailed
from hybridpos.rosengine import run_ros
from hybridpos.scoring import score_recording

PROGRAM = PROGRAM_DIR / "corner_r5.ngc"


@pytest.fixture(scope="module")
def config():
    return load_config()


@pytest.fixture(scope="module")
def ros_runs(tmp_path_factory: pytest.TempPathFactory, config) -> dict[str, Path]:
    """One recorded graph run per strategy, shared by the tests of this module."""
    out = {}
    for strategy in ("none", "frequency_split"):
        bag = tmp_path_factory.mktemp("bags") / f"{strategy}.mcap"
        run_ros(PROGRAM, StrategySettings(strategy), config, bag_path=bag)
        out[strategy] = bag
    return out


def test_every_per_cycle_topic_is_recorded_once_per_cycle_without_gaps(ros_runs: dict[str, Path]) -> None:
    info = open_bag(ros_runs["frequency_split"])
    assert not info.cut
    cycles = {t.name: info.topics[t.name].count for t in contract.PER_CYCLE_TOPICS}
    assert len(set(cycles.values())) == 1, cycles
    recording = load_recording(ros_runs["frequency_split"])
    period = recording.control_period_ns
    for series in (recording.setpoint, recording.machine_command, recording.scanner_command):
        assert np.all(np.diff(series.stamps_ns) == period)
    fine = np.diff(recording.tcp_actual.times_ns)
    assert np.all(fine == period // load_config().timing.physics_steps_per_cycle)


@pytest.mark.parametrize("strategy", ["none", "frequency_split"])
def test_ros_and_batch_engines_give_the_same_tcp_and_score(ros_runs: dict[str, Path], config, strategy: str) -> None:
    ros = load_recording(ros_runs[strategy])
    batch = engine.run(PROGRAM, StrategySettings(strategy), config).recording
    np.testing.assert_array_equal(ros.tcp_actual.times_ns, batch.tcp_actual.times_ns)
    assert np.max(np.abs(ros.tcp_actual.points_m - batch.tcp_actual.points_m)) <= 1e-9
    assert score_recording(ros).to_dict() == score_recording(batch).to_dict()


def _child_pids(name: str) -> list[int]:
    """PIDs of this process's children whose command line mentions `name` (from /proc)."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes().decode(errors="replace")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == os.getpid() and name in cmdline:
            pids.append(int(stat.parent.name))
    return pids


def test_a_killed_node_stops_the_graph_within_5_s_and_leaves_a_closed_bag(tmp_path: Path, config) -> None:
    bag = tmp_path / "killed.mcap"
    outcome: dict[str, object] = {}

    def target() -> None:
        try:
            run_ros(PROGRAM_DIR / "mousehole.ngc", StrategySettings("none"), config, bag_path=bag)
        except RunFailed as exc:
            outcome["error"], outcome["at"] = exc, time.monotonic()

    thread = threading.Thread(target=target)
    thread.start()
    deadline = time.monotonic() + 60
    while not (bag.exists() and bag.stat().st_size > 50_000):  # the run is under way
        assert time.monotonic() < deadline and thread.is_alive(), "the run did not start"
        time.sleep(0.05)
    (pid,) = _child_pids(contract.COMPENSATOR)
    killed_at = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    thread.join(timeout=30)
    assert outcome["at"] - killed_at < 5.0
    assert "compensator_node exited with code -9" in str(outcome["error"])
    assert not any(_child_pids(name) for name in (*contract.NODES, "hybridpos_recorder"))
    info = open_bag(bag)
    assert not info.cut and info.topics[contract.TCP_TRUE.name].count > 0


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["kalman_acc", "kalman_current", "kalman_acc_scheduled",
                                      "kalman_current_scheduled"])
def test_ros_and_batch_engines_agree_for_the_model_based_strategies(tmp_path: Path, config, strategy: str) -> None:
    """Slow: needs identified models (the cache, identified first when empty, as `run` does)."""
    from hybridpos.model_cache import ensure_models

    ensure_models(config, strategy)
    bag = tmp_path / f"{strategy}.mcap"
    run_ros(PROGRAM, StrategySettings(strategy), config, bag_path=bag)
    ros = load_recording(bag)
    batch = engine.run(PROGRAM, StrategySettings(strategy), config).recording
    assert np.max(np.abs(ros.tcp_actual.points_m - batch.tcp_actual.points_m)) <= 1e-9
    assert score_recording(ros).to_dict() == score_recording(batch).to_dict()
