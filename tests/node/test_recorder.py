"""The recorder process: records what is published, stops at the end stamp or on a signal, closes the bag."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import time
from collections.abc import Iterator
from functools import partial
from pathlib import Path

import pytest
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from hybridpos import contract as c
from hybridpos.bagio import open_bag, stamp_gaps
from hybridpos.launcher import console_script, private_environment
from hybridpos.rosio import qos_profile, topic_class
from tests.conftest import spin_until
from tests.unit import bag_synth

CYCLES = 20
END_NS = (CYCLES - 1) * bag_synth.PERIOD_NS
DEADLINE_S = 20.0


class Publisher:
    """An in-test node with a publisher on every contract topic, in the test's private domain."""

    def __init__(self, context: object) -> None:
        self.node = Node("fake_graph", context=context)
        self.pubs = {t.name: self.node.create_publisher(topic_class(t), t.name, qos_profile(t.qos)) for t in c.TOPICS}
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def wait_for_recorder(self) -> None:
        """Until the recorder's readers have matched too: a warm-up cycle 0 on every topic is acknowledged
        (the publisher side may see the match first; a sample sent before the reader side matched is lost)."""
        spin_until(self.executor, lambda: all(p.get_subscription_count() > 0 for p in self.pubs.values()), DEADLINE_S)
        self.publish(bag_synth.cycles(1))
        assert all(p.wait_for_all_acked(Duration(seconds=DEADLINE_S)) for p in self.pubs.values())

    def publish(self, messages: list[tuple[str, bytes]]) -> None:
        for topic, data in messages:
            self.pubs[topic].publish(data)

    def publish_paced(self, messages: list[tuple[str, bytes]], rate_hz: float) -> float:
        """Publish cycle k (from one /clock to the next) at start + k / rate_hz; returns the seconds taken."""
        batches: list[list[tuple[str, bytes]]] = [[]]
        for message in messages:
            if message[0] == c.CLOCK.name and any(t == c.CLOCK.name for t, _ in batches[-1]):
                batches.append([])
            batches[-1].append(message)
        start = time.perf_counter()
        for k, batch in enumerate(batches):
            while time.perf_counter() < start + k / rate_hz:
                pass  # busy-wait: sleep() is too coarse for 1 ms
            self.publish(batch)
        return time.perf_counter() - start


@pytest.fixture
def graph(ros_context: object) -> Iterator[Publisher]:
    pub = Publisher(ros_context)
    yield pub
    pub.node.destroy_node()


def start(context: object, *args: str, cwd: Path, file_size_limit: int | None = None) -> subprocess.Popen[str]:
    """The recorder in the test's domain; `file_size_limit` (bytes, RLIMIT_FSIZE) makes its writes fail beyond it
    as on a full disk (EFBIG instead of ENOSPC: the same OSError path, no root or mount needed)."""
    env = private_environment(context.get_domain_id())  # type: ignore[attr-defined]
    limit = None if file_size_limit is None else partial(resource.setrlimit, resource.RLIMIT_FSIZE,
                                                            (file_size_limit, file_size_limit))
    return subprocess.Popen([console_script("hybridpos_recorder"), *args], env=env, cwd=cwd, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, preexec_fn=limit)


def finish(proc: subprocess.Popen[str]) -> tuple[int, str]:
    try:
        out, _ = proc.communicate(timeout=DEADLINE_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"recorder still running after {DEADLINE_S} s:\n{out}")
    return proc.returncode, out


def test_recorder_records_every_message_and_exits_at_the_end_stamp(graph: Publisher, ros_context: object,
                                                                   tmp_path: Path) -> None:
    program = tmp_path / "square.ngc"
    program.write_text("G1 X0.01 F1200\n")
    bag = tmp_path / "run.mcap"
    proc = start(ros_context, "--out", str(bag), "--end-stamp-ns", str(END_NS), "--attach", f"program={program}",
                 "--metadata", "strategy=none", "--metadata", "cutoff_frequency_hz=3.0",
                 "--outcome-out", "/proc/outcome.json", cwd=tmp_path)  # unwritable: the bag closes all the same
    graph.wait_for_recorder()
    messages = bag_synth.cycles(CYCLES - 1, first=1)
    before_ns = time.time_ns()
    graph.publish(messages)
    rc, out = finish(proc)
    assert rc == 0, out
    assert "hybridpos_recorder: warning: cannot write /proc/outcome.json" in out
    info = open_bag(bag)
    assert not info.cut
    for topic in c.TOPICS:  # after the warm-up: raw bytes, in order, none missing (DDS pads to 4 bytes)
        sent = [d for t, d in messages if t == topic.name]
        got = info.messages[topic.name].data
        assert len(got) == len(sent) + 1, topic.name
        assert all(g[: len(s)] == s and len(g) - len(s) < 4 for g, s in zip(got[1:], sent, strict=True)), topic.name
    scale = info.messages[c.LINEAR_SCALE.name]
    assert scale.log_time_ns == [k * bag_synth.PERIOD_NS for k in range(CYCLES)]
    assert all(before_ns <= t <= time.time_ns() for t in scale.publish_time_ns[1:])  # wall receive time
    assert info.attachment_text("program") == program.read_text()
    assert info.metadata == {"contract_version": str(c.CONTRACT_VERSION), "strategy": "none",
                             "cutoff_frequency_hz": "3.0", "program_name": "square.ngc",
                             "end_stamp_ns": str(END_NS),  # from --end-stamp-ns
                             "outcome": "completed"}  # every per-cycle topic reached the end stamp, no fault status


@pytest.mark.parametrize(("sig", "executor"), [(signal.SIGINT, "events"), (signal.SIGTERM, "events"),
                                               (signal.SIGTERM, "single")])
def test_a_signal_closes_the_bag_and_exits_zero(graph: Publisher, ros_context: object, tmp_path: Path,
                                                sig: signal.Signals, executor: str) -> None:
    bag = tmp_path / "stopped.mcap"
    proc = start(ros_context, "--out", str(bag), "--executor", executor, cwd=tmp_path)
    graph.wait_for_recorder()
    graph.publish(bag_synth.cycles(2, first=1))
    proc.send_signal(sig)
    rc, out = finish(proc)
    assert rc == 0, out
    info = open_bag(bag)
    assert not info.cut and 1 <= info.topics[c.CLOCK.name].count <= 3


def test_no_write_only_watches_for_the_end_stamp(graph: Publisher, ros_context: object, tmp_path: Path) -> None:
    outcome = tmp_path / "outcome.json"
    proc = start(ros_context, "--no-write", "--end-stamp-ns", str(END_NS), "--outcome-out", str(outcome), cwd=tmp_path)
    graph.wait_for_recorder()
    messages = bag_synth.cycles(CYCLES - 1, first=1)
    graph.publish([m for m in messages if m[0] != c.TCP_ERROR.name])  # one per-cycle topic lags behind
    assert all(p.wait_for_all_acked(Duration(seconds=DEADLINE_S)) for p in graph.pubs.values())
    assert proc.poll() is None
    graph.publish([m for m in messages if m[0] == c.TCP_ERROR.name])
    rc, out = finish(proc)
    assert rc == 0, out
    assert os.listdir(tmp_path) == ["outcome.json"]  # no bag; the outcome, for a run without one
    assert json.loads(outcome.read_text()) == {"outcome": "completed", "message": ""}


@pytest.mark.parametrize(("args", "message"), [
    ([], "one of the arguments --out --no-write is required"),
    (["--no-write", "--attach", "program=/nonexistent.ngc"], "--attach program=/nonexistent.ngc: cannot read"),
    (["--no-write", "--metadata", "novalue"], "--metadata expects NAME=VALUE"),
    (["--out", "/nonexistent/dir/run.mcap"], "cannot write /nonexistent/dir/run.mcap"),
])
def test_bad_arguments_exit_2_with_a_reason(tmp_path: Path, args: list[str], message: str) -> None:
    proc = subprocess.run([console_script("hybridpos_recorder"), *args], check=False, capture_output=True,
                          text=True,
                          timeout=DEADLINE_S, env=private_environment(0), cwd=tmp_path)
    assert proc.returncode == 2 and message in proc.stderr


def test_a_killed_recorder_leaves_a_bag_recovered_up_to_its_last_chunk(graph: Publisher, ros_context: object,
                                                                      tmp_path: Path) -> None:
    bag = tmp_path / "killed.mcap"
    proc = start(ros_context, "--out", str(bag), "--attach", f"program={__file__}", cwd=tmp_path)
    graph.wait_for_recorder()
    graph.publish_paced(bag_synth.cycles(400, first=1), rate_hz=500)  # more than one 512 KiB chunk
    spin_until(graph.executor, lambda: bag.stat().st_size > 100_000, DEADLINE_S)  # a chunk reached the file
    proc.kill()
    finish(proc)
    info = open_bag(bag)
    assert info.cut and info.last_stamp_ns is not None and info.last_stamp_ns >= 100 * bag_synth.PERIOD_NS
    assert info.attachment_text("program") == Path(__file__).read_text()
    assert stamp_gaps(info.topics[c.SETPOINT.name].stamps_ns, bag_synth.PERIOD_NS) == []


def test_a_recorder_that_cannot_write_stops_with_one_line_and_leaves_a_cut_bag(graph: Publisher, ros_context: object,
                                                                              tmp_path: Path) -> None:
    bag = tmp_path / "full.mcap"
    proc = start(ros_context, "--out", str(bag), "--attach", f"program={__file__}", cwd=tmp_path,
                 file_size_limit=200_000)
    graph.wait_for_recorder()
    graph.publish_paced(bag_synth.cycles(1500, first=1), rate_hz=500)  # more than the limit
    rc, out = finish(proc)
    assert rc == 1, out
    assert "Traceback" not in out and "Exception" not in out
    assert f"hybridpos_recorder: error: cannot write {bag} (File too large) at /" in out
    assert "the bag is cut after its last complete chunk" in out
    info = open_bag(bag)
    assert info.cut and bag.stat().st_size <= 200_000
    assert info.last_complete_stamp_ns is not None and info.last_complete_stamp_ns >= 100 * bag_synth.PERIOD_NS
    assert stamp_gaps(info.topics[c.SETPOINT.name].stamps_ns, bag_synth.PERIOD_NS) == []


def test_all_records_remapped_and_foreign_topics_with_the_program_given(graph: Publisher, ros_context: object,
                                                                        tmp_path: Path) -> None:
    """--all: a contract topic under a namespace keeps its stamps; a topic outside the contract is logged at the
    latest stamp recorded so far. --program attaches the file."""
    from std_msgs.msg import String

    program = tmp_path / "part.ngc"
    program.write_text("G1 X0.01 F1200\n")
    remapped, note = "/m1" + c.MACHINE_COMMAND.name, "/operator/note"
    node = graph.node
    extra = {remapped: node.create_publisher(topic_class(c.MACHINE_COMMAND), remapped,
                                             qos_profile(c.MACHINE_COMMAND.qos)),
             note: node.create_publisher(String, note, 10)}
    bag = tmp_path / "all.mcap"
    proc = start(ros_context, "--out", str(bag), "--all", "--program", str(program), cwd=tmp_path)
    graph.wait_for_recorder()
    spin_until(graph.executor, lambda: all(p.get_subscription_count() > 0 for p in extra.values()), DEADLINE_S)
    messages = bag_synth.cycles(5, first=1)
    graph.publish(messages)
    for _topic, data in (m for m in messages if m[0] == c.MACHINE_COMMAND.name):
        extra[remapped].publish(data)
    assert all(p.wait_for_all_acked(Duration(seconds=DEADLINE_S)) for p in (*graph.pubs.values(), extra[remapped]))
    extra[note].publish(String(data="nozzle changed"))
    assert extra[note].wait_for_all_acked(Duration(seconds=DEADLINE_S))
    proc.send_signal(signal.SIGINT)
    rc, out = finish(proc)
    assert rc == 0, out
    info = open_bag(bag)
    assert info.messages[remapped].log_time_ns == [k * bag_synth.PERIOD_NS for k in range(1, 6)]
    assert info.topics[note].type_name == "std_msgs/msg/String" and info.topics[note].count == 1
    (noted,) = info.messages[note].log_time_ns  # the latest stamp the recorder had written: timing-dependent
    assert 0 <= noted <= 5 * bag_synth.PERIOD_NS
    assert info.attachment_text("program") == program.read_text() and info.metadata["program_name"] == "part.ngc"
    qos = {q["topic_metadata"]["name"]: q["topic_metadata"]["offered_qos_profiles"][0]
           for q in info.rosbag2()["topics_with_message_count"]}
    assert qos[remapped]["depth"] == c.PER_CYCLE_DEPTH and qos[note]["durability"] == "volatile"


def test_topics_records_exactly_the_names_given(graph: Publisher, ros_context: object, tmp_path: Path) -> None:
    bag = tmp_path / "some.mcap"
    proc = start(ros_context, "--out", str(bag), "--topics", c.TCP_ERROR.name, c.CLOCK.name, cwd=tmp_path)
    spin_until(graph.executor, lambda: graph.pubs[c.TCP_ERROR.name].get_subscription_count() > 0, DEADLINE_S)
    messages = bag_synth.cycles(3)
    graph.publish(messages)
    assert graph.pubs[c.TCP_ERROR.name].wait_for_all_acked(Duration(seconds=DEADLINE_S))
    assert graph.pubs[c.CLOCK.name].wait_for_all_acked(Duration(seconds=DEADLINE_S))
    proc.send_signal(signal.SIGINT)
    rc, out = finish(proc)
    assert rc == 0, out
    info = open_bag(bag)
    assert set(info.topics) == {c.TCP_ERROR.name, c.CLOCK.name} and info.topics[c.TCP_ERROR.name].count == 3
