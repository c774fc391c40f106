"""Two machines in one ROS domain under different namespaces: no crosstalk, each bag as a private run's (one
with a parameters file passed through to its nodes); and the nodes run by hand on sim time end by themselves
after stop_time_s (exit 0)."""

from __future__ import annotations

import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from compensator_node.strategy import StrategySettings
from hybridpos import contract, engine
from hybridpos.bagio import load_recording, open_bag
from hybridpos.bagwriter import NAMESPACE_KEY
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.launcher import DomainLease, console_script, namespace_args, private_environment
from hybridpos.replay import replay
from hybridpos.rosengine import run_ros

PROGRAM = PROGRAM_DIR / "corner_r5.ngc"
STORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.mark.slow  # two graphs at once, 40 s; by-hand namespaced nodes and the live view stay in CI
def test_two_machines_in_one_domain_do_not_hear_each_other(tmp_path: Path) -> None:
    config = load_config()
    lease = DomainLease()
    runs = {"m1": StrategySettings("none"), "m2": StrategySettings("frequency_split")}
    params_file = tmp_path / "params.yaml"  # m2's nodes get it after hybridpos' own arguments: it wins
    params_file.write_text("/**/compensator_node:\n  ros__parameters:\n    cutoff_frequency_hz: 5\n")
    user_args = {"m1": [], "m2": ["--params-file", str(params_file)]}
    ran = {"m1": runs["m1"], "m2": StrategySettings("frequency_split", cutoff_frequency_hz=5.0)}
    failures: list[BaseException] = []

    def run(ns: str) -> None:
        try:
            run_ros(PROGRAM, runs[ns], config, bag_path=tmp_path / f"{ns}.mcap", namespace=ns,
                    domain_id=lease.domain_id, user_ros_args=user_args[ns])
        except BaseException as exc:  # reported below
            failures.append(exc)

    threads = [threading.Thread(target=run, args=(ns,)) for ns in runs]
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=300)
    finally:
        lease.release()
    assert not failures, failures
    for ns, settings in ran.items():
        bag = tmp_path / f"{ns}.mcap"
        info = open_bag(bag)
        assert info.metadata[NAMESPACE_KEY] == f"/{ns}"
        assert info.metadata["cutoff_frequency_hz"] == repr(settings.cutoff_frequency_hz)  # as the node had it
        assert info.topics[contract.MACHINE_COMMAND.name].name == f"/{ns}/machine/command"
        for topic in (contract.CLOCK, contract.TF, contract.TF_STATIC, contract.DIAGNOSTICS):
            assert info.topics[topic.name].name == f"/{ns}{topic.name}"
        tf = STORE.deserialize_cdr(info.messages[contract.TF_STATIC.name].data[0], contract.TF_STATIC.type_name)
        assert tf.transforms and all(t.header.frame_id.startswith(f"{ns}/") and t.child_frame_id.startswith(f"{ns}/")
                                     for t in tf.transforms)
        ros = load_recording(bag)
        batch = engine.run(PROGRAM, settings, config).recording
        stamps = ros.machine_command.stamps_ns
        assert np.all(np.diff(stamps) == config.timing.control_period_ns)  # one machine's cycles, no other's
        np.testing.assert_array_equal(ros.machine_command.p1, batch.machine_command.p1)
    replayed = replay(tmp_path / "m2.mcap", contract.COMPENSATOR, out_path=tmp_path / "m2_replay.mcap").out_path
    for topic in (contract.MACHINE_COMMAND, contract.SCANNER_COMMAND):  # re-run in m2: the same bytes, frame ids too
        assert open_bag(replayed).messages[contract.replay_name(topic)].data == open_bag(
            tmp_path / "m2.mcap").messages[topic.name].data


def test_nodes_by_hand_on_sim_time_end_by_themselves_after_stop_time_s(tmp_path: Path) -> None:
    """`-p use_sim_time:=true` on every node, an integer stop_time_s, a namespace: the graph runs to the stop
    time and each node exits 0 (no launcher, no recorder)."""
    lease = DomainLease()
    args = ["--ros-args", "-p", "use_sim_time:=true", "-p", "stop_time_s:=1", *namespace_args("by_hand")]
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in contract.NODES}  # noqa: SIM115 (closed below)
    procs = {}
    try:
        env = private_environment(lease.domain_id)
        procs = {name: subprocess.Popen([console_script(name), *args], env=env, stdout=logs[name],
                                        stderr=subprocess.STDOUT) for name in contract.NODES}
        deadline = time.monotonic() + 120
        while any(p.poll() is None for p in procs.values()) and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
        for f in logs.values():
            f.close()
        lease.release()
    codes = {name: p.returncode for name, p in procs.items()}
    assert codes == dict.fromkeys(contract.NODES, 0), {n: (tmp_path / f"{n}.log").read_text()[-800:] for n in codes}
    assert "last cycle 1000 done" in (tmp_path / f"{contract.SIM}.log").read_text()
