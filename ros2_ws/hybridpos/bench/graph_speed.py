"""`hybridpos bench graph`: lockstep cycles per second of the four node processes with the recorder on,
against the bare four-process rclpy ring of hybridpos.bench.chain_reference measured in the same run (just
before and just after the graph; their mean is the reference). Required (a bound row,
hybridpos.bench.bounds): graph cycles/s ÷ ring steps/s >= GRAPH_OVER_CHAIN_REQUIRED; absolute rates depend on
the load of the machine and are reported only. The batch figures carry their own bounds.

The rate is measured from the bag itself: the wall receive times (MCAP publish_time) of the /clock
messages, so process start-up and discovery are left out; `steady` leaves out the first WARMUP_STEPS cycles
too, as the ring does (the ratio is taken there). CPU per process comes from /proc, sampled by the launcher.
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
from hybridpos.bench.chain_reference import WARMUP_STEPS, bench_chain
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
    """The whole lockstep (first to last /clock) and its steady part (from cycle WARMUP_STEPS on, as the ring
    leaves out its first WARMUP_STEPS steps): cycles/s, real-time factor, CPU µs per cycle of each process."""
    config = config or load_config()
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bench.mcap"
        run = run_ros(program, StrategySettings(strategy), config, bag_path=bag)
        times = clock_receive_times_s(bag)
    timeline = run.launch.cpu_timeline
    steady = times[WARMUP_STEPS:] if len(times) > 2 * WARMUP_STEPS else times
    return {"program": program.name, "strategy": strategy, "cycles": len(times),
            "run_wall_s_with_startup": round(run.launch.wall_time_s, 2),
            "executor": os.environ.get("HYBRIDPOS_EXECUTOR", "events"),
            "lockstep": _rates(times, lockstep_cpu_s(timeline, times[0]), config),
            "steady": {"from_cycle": len(times) - len(steady),
                       **_rates(steady, lockstep_cpu_s(timeline, steady[0]), config)}}


def _rates(times: list[float], cpu: dict[str, float], config: MachineConfig) -> dict[str, Any]:
    cycles, wall_s = len(times), times[-1] - times[0]
    return {"cycles_per_s": round((cycles - 1) / wall_s, 1), "wall_s": round(wall_s, 3),
            "realtime_factor": round((cycles - 1) * config.timing.control_period_s / wall_s, 3),
            "cpu_us_per_cycle": {name: round(1e6 * v / cycles, 1) for name, v in cpu.items()},
            "cpu_us_per_cycle_all": round(1e6 * sum(cpu.values()) / cycles, 1),
            "cpu_share_of_2_cores_percent": round(100 * sum(cpu.values()) / (2 * wall_s), 1)}


def bench_graph_and_batch() -> dict[str, Any]:
    """`hybridpos bench graph`: the ROS engine's lockstep rate against the bare ring's, and the batch engine's."""
    from hybridpos.bench.batch_speed import bench_batch

    before = bench_chain()
    ros = bench_graph()
    after = bench_chain()
    batch = bench_batch()
    chain_steps_per_s = (before["steps_per_s"] + after["steps_per_s"]) / 2
    ratio = ros["steady"]["cycles_per_s"] / chain_steps_per_s
    ros_rtf = ros["lockstep"]["realtime_factor"]
    return {"ros": ros, "chain_reference": {"before": before, "after": after,
                                            "steps_per_s": round(chain_steps_per_s, 1)},
            "graph_over_chain": round(ratio, 3), "batch": batch, "batch_over_ros_realtime_factor": {
                "no_bag": round(batch["batch"]["realtime_factor"] / ros_rtf, 1),
                "with_bag": round(batch["batch_with_bag"]["realtime_factor"] / ros_rtf, 1)},
            "required": [judge("steady lockstep cycles/s ÷ bare 4-process rclpy ring steps/s (same run)", ratio,
                               lower=GRAPH_OVER_CHAIN_REQUIRED, unit="x", digits=3)]}
