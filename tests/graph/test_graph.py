"""The whole graph headless, as processes: lockstep, recording, both engines agree, crashes stop cleanly,
realtime mode completes."""

from __future__ import annotations

import ipaddress
import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from compensator_node.strategy import StrategySettings
from hybridpos import contract, engine
from hybridpos.bagio import load_recording, open_bag
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.engine import last_cycle
from hybridpos.errors import RunFailed
from hybridpos.launcher import console_script
from hybridpos.programs import corner_gcode
from hybridpos.realtime_status import realtime_status
from hybridpos.rosengine import run_ros
from hybridpos.scoring import score_recording
from trajectory_node.gcode import load_program
from trajectory_node.planner import plan_path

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
    assert sorted(ros.diagnostics, key=_status_order) == sorted(batch.diagnostics, key=_status_order)


def _status_order(status: object) -> tuple:  # type: ignore[type-arg]
    """Statuses by stamp, name and message (the nodes' statuses reach the recorder in any order)."""
    return (status.stamp_ns, status.name, status.message)  # type: ignore[attr-defined]


def _child_pids(name: str, parent: int | None = None) -> list[int]:
    """PIDs of the children of `parent` (default: this process) whose command line mentions `name` (from /proc)."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes().decode(errors="replace")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == (os.getpid() if parent is None else parent) and name in cmdline:
            pids.append(int(stat.parent.name))
    return pids


def _run_dir(pid: int) -> Path:
    """The temporary run folder of a node process (its config_file parameter is in it)."""
    args = (Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0"))
    return Path(next(a for a in args if a.startswith("config_file:=")).split(":=", 1)[1]).parent


def _wait_under_way(bag: Path, running: Callable[[], bool]) -> None:
    deadline = time.monotonic() + 60
    while not (bag.exists() and bag.stat().st_size > 50_000):  # the run is under way
        assert time.monotonic() < deadline and running(), "the run did not start"
        time.sleep(0.05)


def _kill_during_run(tmp_path: Path, config, name: str) -> tuple[RunFailed, float, Path, Path]:  # type: ignore[no-untyped-def]
    """SIGKILL the child `name` mid-run: (the error, seconds from the kill to run_ros' end, the bag, the run folder)."""
    bag = tmp_path / "killed.mcap"
    outcome: dict[str, object] = {}

    def target() -> None:
        try:
            run_ros(PROGRAM_DIR / "mousehole.ngc", StrategySettings("none"), config, bag_path=bag)
        except RunFailed as exc:
            outcome["error"], outcome["at"] = exc, time.monotonic()

    thread = threading.Thread(target=target)
    thread.start()
    _wait_under_way(bag, thread.is_alive)
    (pid,) = _child_pids(name)
    run_dir = _run_dir(_child_pids(contract.SIM)[0])
    killed_at = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    thread.join(timeout=30)
    assert not any(_child_pids(n) for n in (*contract.NODES, "hybridpos_recorder"))
    return outcome["error"], outcome["at"] - killed_at, bag, run_dir  # type: ignore[return-value]


def _sockets(pid: int) -> list[tuple[str, str]]:
    """(protocol, local address) of every UDP and TCP socket process `pid` holds, from /proc."""
    table = {}
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        for line in Path(f"/proc/net/{proto}").read_text().splitlines()[1:]:
            fields = line.split()
            address = fields[1].rsplit(":", 1)[0]
            if len(address) == 8:  # IPv4, little-endian hex
                address = str(ipaddress.IPv4Address(bytes.fromhex(address)[::-1]))
            else:  # IPv6: four little-endian 32-bit words
                address = str(ipaddress.IPv6Address(b"".join(bytes.fromhex(address[i:i + 8])[::-1]
                                                             for i in range(0, 32, 8))))
            table[fields[9]] = (proto, address)
    inodes = [os.readlink(fd)[8:-1] for fd in Path(f"/proc/{pid}/fd").iterdir()
              if os.readlink(fd).startswith("socket:[")]
    return [table[i] for i in inodes if i in table]


def _is_loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    return ip.is_loopback or (isinstance(ip, ipaddress.IPv6Address) and bool(ip.ipv4_mapped)
                              and ip.ipv4_mapped.is_loopback)


def test_every_socket_of_a_run_is_on_the_loopback_interface_and_shared_memory_carries_the_data(
        tmp_path: Path, config) -> None:  # type: ignore[no-untyped-def]
    """With rmw_fastrtps' LOCALHOST range alone, 20 sockets were bound to 0.0.0.0 and 5 to the machine's
    external address during a run; ros2_ws/config/fastdds_localhost.xml binds every one to 127.0.0.1."""
    bag = tmp_path / "sockets.mcap"
    errors: list[BaseException] = []

    def target() -> None:
        try:
            run_ros(PROGRAM_DIR / "mousehole.ngc", StrategySettings("none"), config, bag_path=bag)
        except BaseException as exc:  # reported by the test
            errors.append(exc)

    thread = threading.Thread(target=target)
    thread.start()
    _wait_under_way(bag, thread.is_alive)
    pids = [p for name in (*contract.NODES, "hybridpos_recorder") for p in _child_pids(name)]
    sockets = {pid: _sockets(pid) for pid in pids}
    shared = {pid: {line.split()[-1] for line in Path(f"/proc/{pid}/maps").read_text().splitlines()
                    if "/dev/shm/fastrtps_" in line} for pid in pids}
    thread.join(timeout=120)
    assert not errors and not thread.is_alive()
    assert len(pids) == 5 and all(sockets.values())
    assert [(pid, s) for pid, held in sockets.items() for s in held if not _is_loopback(s[1])] == []
    assert all(shared.values()), shared  # every process maps Fast DDS shared-memory segments


@pytest.fixture
def ros_log_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros_log"))
    return tmp_path / "ros_log"


def _kept_logs(message: str, ros_log_dir: Path) -> Path:
    kept = Path(message.split("The logs are kept in ")[1].split("\n")[0].rstrip("."))
    assert kept.parent == ros_log_dir and (kept / "recorder.log").is_file()
    return kept


def test_a_killed_node_stops_the_graph_within_5_s_and_leaves_a_closed_bag(tmp_path: Path, config,  # type: ignore[no-untyped-def]
                                                                         ros_log_dir: Path) -> None:
    """A correctness deadline, not a speed claim: DESIGN §7 requires every process stopped and the bag closed
    within 5 s of a crash, and the launcher meets it by its own timers, not by how fast the machine is: it polls
    every 50 ms and escalates SIGINT → SIGTERM → SIGKILL after 1.5 s and 1.0 s (hybridpos.launcher.stop).
    Nodes and recorder that honour SIGINT are down in well under a second even under load; missing 5 s means
    a process ignored SIGINT or the exit went unnoticed, i.e. the shutdown path is broken."""
    error, stopped_after_s, bag, run_dir = _kill_during_run(tmp_path, config, contract.COMPENSATOR)
    assert stopped_after_s < 5.0
    message = str(error)
    assert "compensator_node exited with code -9 (killed by SIGKILL) before the run ended" in message
    info = open_bag(bag)
    assert not info.cut and info.topics[contract.TCP_TRUE.name].count > 0
    assert f"The bag {bag} is closed; it holds every cycle up to stamp {info.last_complete_stamp_ns} ns" in message
    kept = _kept_logs(message, ros_log_dir)
    tail = (kept / "compensator_node.log").read_text().strip().splitlines()[-3:]
    assert tail and all(line in message for line in tail)  # the killed node's last log lines are shown
    assert not run_dir.exists()


def test_a_killed_recorder_is_reported_as_a_cut_bag_and_up_to_which_cycle(tmp_path: Path, config,  # type: ignore[no-untyped-def]
                                                                         ros_log_dir: Path) -> None:
    error, stopped_after_s, bag, run_dir = _kill_during_run(tmp_path, config, "hybridpos_recorder")
    assert stopped_after_s < 5.0
    message = str(error)
    assert message.startswith("recorder exited with code -9 (killed by SIGKILL) before the run ended; every process "
                              "was stopped.")
    info = open_bag(bag)
    assert info.cut and info.last_complete_stamp_ns is not None
    assert f"The bag {bag} was cut (" in message and "closed" not in message
    assert f"it holds every cycle up to stamp {info.last_complete_stamp_ns} ns" in message
    _kept_logs(message, ros_log_dir)
    assert not run_dir.exists()


@pytest.mark.parametrize("sig", [pytest.param(signal.SIGINT, marks=pytest.mark.slow), signal.SIGTERM],
                         ids=["SIGINT", "SIGTERM"])  # one handler: SIGINT in the slow tier (CI time)
def test_a_stop_signal_to_the_launcher_stops_the_run_cleanly(tmp_path: Path, ros_log_dir: Path,
                                                             sig: signal.Signals) -> None:
    """`hybridpos run` as the user starts it: SIGTERM stops it as Ctrl-C does, with the same message, and
    leaves no process and no temporary folder behind."""
    bag = tmp_path / "stopped.mcap"
    proc = subprocess.Popen([console_script("hybridpos"), "run", str(PROGRAM_DIR / "mousehole.ngc"), "--bag", str(bag)],
                            env={**os.environ, "ROS_LOG_DIR": str(ros_log_dir)}, cwd=tmp_path, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _wait_under_way(bag, lambda: proc.poll() is None)
        children = [p for n in (*contract.NODES, "hybridpos_recorder") for p in _child_pids(n, proc.pid)]
        run_dir = _run_dir(_child_pids(contract.SIM, proc.pid)[0])
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 1, err
    assert "Traceback" not in err
    assert err.startswith(f"hybridpos run: error: interrupted ({sig.name}); every process was stopped. "
                          f"The bag {bag} is closed; it holds every cycle up to stamp "
                          f"{open_bag(bag).last_complete_stamp_ns} ns")
    _kept_logs(err, ros_log_dir)
    assert not run_dir.exists()
    assert not [pid for pid in children if Path(f"/proc/{pid}").exists()]


def test_a_realtime_run_finishes_with_a_complete_readable_bag(tmp_path: Path, config) -> None:  # type: ignore[no-untyped-def]
    """`--mode realtime` paces sim_node to the wall clock and uses the latest command; on a loaded machine the
    graph may lag behind the wall clock, so only what is deterministic is asserted: the run ends, the bag is
    closed and holds one message per per-cycle topic for every cycle through the last, it decodes, and sim_node's
    final realtime status counts every cycle and is an ERROR exactly when the lag exceeded max_lag_cycles."""
    program = tmp_path / "corner_short.ngc"
    program.write_text(corner_gcode(5.0, leg_mm=10.0))
    bag = tmp_path / "realtime.mcap"
    run_ros(program, StrategySettings("frequency_split"), config, bag_path=bag, mode="realtime")
    info = open_bag(bag)
    path = plan_path(load_program(program, travel=config.travel), config.path_limits)
    cycles = last_cycle(path.duration_s, config) + 1
    assert not info.cut
    assert {t.name: info.topics[t.name].count for t in contract.PER_CYCLE_TOPICS} == {
        t.name: cycles for t in contract.PER_CYCLE_TOPICS}
    recording = load_recording(bag)
    for series in (recording.setpoint, recording.machine_command, recording.scanner_command):
        np.testing.assert_array_equal(series.stamps_ns, np.arange(cycles) * recording.control_period_ns)
    status = realtime_status(recording)  # the verdict: counted, never silent
    assert status is not None and status.values["cycles"] == str(cycles - 1)
    lag, allowed = int(status.values["max_lag_cycles_seen"]), int(status.values["max_lag_cycles"])
    assert (status.level == 2) == (lag > allowed)
    assert (status.level == 0) == (lag <= allowed and status.values["deadline_misses"] == "0")
    assert score_recording(recording).outcome == ("degraded" if lag > allowed else "completed")


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["kalman_acc", "kalman_current", "kalman_acc_scheduled",
                                      "kalman_current_scheduled", "kalman_acc_adaptive", "kalman_current_adaptive",
                                      "input_shaper_ei"])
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
    for key in ("models_dir", "models_plant_config_hash"):  # which models were used, said alike by both
        assert ros.metadata[key] == batch.metadata[key]


@pytest.mark.slow
def test_a_sensor_fault_acts_identically_in_both_engines(tmp_path: Path) -> None:
    """Slow (kalman_acc models): the stuck accelerometer of the targets, ROS against batch: the same sensor
    bytes, TCP, statuses and outcome."""
    from hybridpos.model_cache import ensure_models

    config = load_config(overrides={"faults": [{"signal": "accelerometer", "axis": "x", "kind": "stuck",
                                                "start_s": 0.55}]})
    ensure_models(config, "kalman_acc")
    mousehole = PROGRAM_DIR / "mousehole.ngc"
    bag = tmp_path / "stuck.mcap"
    run_ros(mousehole, StrategySettings("kalman_acc"), config, bag_path=bag)
    ros = load_recording(bag)
    batch = engine.run(mousehole, StrategySettings("kalman_acc"), config).recording
    np.testing.assert_array_equal(ros.specific_force.values, batch.specific_force.values)
    assert np.max(np.abs(ros.tcp_actual.points_m - batch.tcp_actual.points_m)) <= 1e-9
    assert sorted(ros.diagnostics, key=_status_order) == sorted(batch.diagnostics, key=_status_order)
    assert open_bag(bag).metadata["outcome"] == batch.metadata["outcome"] == "degraded"
