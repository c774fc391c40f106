"""`hybridpos bench graph`: lockstep cycles per second of the four node processes with the recorder on,
against the bare four-process rclpy ring of hybridpos.bench.chain_reference measured in the same run (just
before and just after the graph; their mean is the reference). Required (a bound row,
hybridpos.bench.bounds): graph cycles/s ÷ ring steps/s >= GRAPH_OVER_CHAIN_REQUIRED; absolute rates depend on
the load of the machine and are reported only. The batch figures carry their own bounds.

The rate is measured from the bag itself: the wall receive times (MCAP publish_time) of the first and
the last /clock message, so process start-up and discovery are left out. CPU per process comes from
/proc at the end of the run.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from compensator_node.strategy import StrategySettings
from hybridpos import contract
from hybridpos.bench.bounds import judge
from hybridpos.bench.chain_reference import bench_chain
from hybridpos.config import PROGRAM_DIR, MachineConfig, load_config
from hybridpos.rosengine import run_ros

DEFAULT_PROGRAM = PROGRAM_DIR / "mousehole.ngc"
GRAPH_OVER_CHAIN_REQUIRED = 0.6


def clock_receive_times_s(bag_path: Path) -> list[float]:
    """Wall receive times (s since the epoch) of every /clock message of a bag."""
    with open(bag_path, "rb") as f:
        return [m.publish_time / contract.NS_PER_S
                for _, _, m in make_reader(f).iter_messages(topics=[contract.CLOCK.name])]


def lockstep_cpu_s(timeline: list[tuple[float, dict[str, float]]], start_s: float) -> dict[str, float]:
    """CPU seconds each process spent from the last sample before `start_s` to the end of the run."""
    before = [cpu for t, cpu in timeline if t <= start_s] or [timeline[0][1]]
    end = timeline[-1][1]
    return {name: end[name] - before[-1].get(name, 0.0) for name in end}


def bench_graph(program: Path = DEFAULT_PROGRAM, strategy: str = "frequency_split",
                config: MachineConfig | None = None) -> dict[str, Any]:
    config = config or load_config()
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bench.mcap"
        run = run_ros(program, StrategySettings(strategy), config, bag_path=bag)
        times = clock_receive_times_s(bag)
    cycles, wall_s = len(times), times[-1] - times[0]
    cpu = lockstep_cpu_s(run.launch.cpu_timeline, times[0])
    return {
        "program": program.name, "strategy": strategy, "cycles": cycles, "lockstep_wall_s": round(wall_s, 3),
        "cycles_per_s": round((cycles - 1) / wall_s, 1), "realtime_factor": round(
            (cycles - 1) * config.timing.control_period_s / wall_s, 3),
        "run_wall_s_with_startup": round(run.launch.wall_time_s, 2),
        "lockstep_cpu_s": {name: round(v, 2) for name, v in cpu.items()},
        "lockstep_cpu_us_per_cycle": {name: round(1e6 * v / cycles, 1) for name, v in cpu.items()},
        "cpu_share_of_2_cores_percent": round(100 * sum(cpu.values()) / (2 * wall_s), 1),
        "executor": os.environ.get("HYBRIDPOS_EXECUTOR", "events"),
    }


def bench_graph_and_batch() -> dict[str, Any]:
    """`hybridpos bench graph`: the ROS engine's lockstep rate against the bare ring's, and the batch engine's."""
    from hybridpos.bench.batch_speed import bench_batch

    before = bench_chain()
    ros = bench_graph()
    after = bench_chain()
    batch = bench_batch()
    chain_steps_per_s = (before["steps_per_s"] + after["steps_per_s"]) / 2
    ratio = ros["cycles_per_s"] / chain_steps_per_s
    ros_rtf = ros["realtime_factor"]
    return {"ros": ros, "chain_reference": {"before": before, "after": after,
                                            "steps_per_s": round(chain_steps_per_s, 1)},
            "graph_over_chain": round(ratio, 3), "batch": batch, "batch_over_ros_realtime_factor": {
                "no_bag": round(batch["batch"]["realtime_factor"] / ros_rtf, 1),
                "with_bag": round(batch["batch_with_bag"]["realtime_factor"] / ros_rtf, 1)},
            "required": [judge("lockstep cycles/s ÷ bare 4-process rclpy ring steps/s (same run)", ratio,
                               lower=GRAPH_OVER_CHAIN_REQUIRED, unit="x", digits=3)]}
