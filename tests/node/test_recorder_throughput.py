"""Benchmark: the recorder keeps up with the lockstep rate (DESIGN §8) and what CPU it needs.

The default EventsExecutor records 1000 cycles/s (11 per-cycle topics) without loss; the
SingleThreadedExecutor fallback keeps up with 500 cycles/s but not with 1000 (it loses messages there).

    .venv/bin/pytest -q -s -m slow tests/node/test_recorder_throughput.py
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import pytest

from hybridpos import contract as c
from hybridpos.bagio import open_bag
from hybridpos.launcher import console_script, private_environment
from tests.node.test_recorder import DEADLINE_S, Publisher
from tests.unit import bag_synth

CYCLES = 3000


def _cpu_s(pid: int) -> float:
    """User + system CPU time of a running process, from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.slow
@pytest.mark.parametrize(("executor", "rate_hz"), [("events", 1000), ("events", 500), ("single", 500)])
def test_recorder_keeps_up_with_the_lockstep_rate(ros_context: object, tmp_path: Path, executor: str,
                                                   rate_hz: int) -> None:
    graph = Publisher(ros_context)
    messages = bag_synth.cycles(CYCLES - 1, first=1)  # after wait_for_recorder's warm-up cycle 0
    bag = tmp_path / "fast.mcap"
    env = private_environment(ros_context.get_domain_id())  # type: ignore[attr-defined]
    proc = subprocess.Popen([console_script("hybridpos_recorder"), "--out", str(bag), "--executor", executor,
                             "--end-stamp-ns", str((CYCLES - 1) * bag_synth.PERIOD_NS)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    graph.wait_for_recorder()
    idle_cpu_s = _cpu_s(proc.pid)
    publish_s = graph.publish_paced(messages, rate_hz)
    deadline = time.monotonic() + DEADLINE_S
    pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
    while pid == 0 and time.monotonic() < deadline:
        time.sleep(0.05)  # waiting on a child process, not on ROS
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
    if pid == 0:
        proc.kill()
        pytest.fail(f"recorder did not reach the end stamp within {DEADLINE_S} s")
    proc.returncode = os.waitstatus_to_exitcode(status)
    cpu_s = usage.ru_utime + usage.ru_stime - idle_cpu_s
    info = open_bag(bag)
    recorded = sum(t.count for t in info.topics.values())
    lost = {name: len([m for m in messages if m[0] == name]) + 1 - t.count for name, t in info.topics.items()}
    print(f"\nrecorder[{executor}] {CYCLES} cycles at {CYCLES / publish_s:.0f} cycles/s: CPU after start-up "
          f"{cpu_s:.2f} s = {cpu_s / publish_s:.2f} of a core, {1e6 * cpu_s / recorded:.1f} us/message; "
          f"lost {sum(lost.values())} of {len(messages)} {({k: v for k, v in lost.items() if v})}")
    assert proc.returncode == 0
    assert recorded == len(messages) + len(c.TOPICS)
    graph.node.destroy_node()
