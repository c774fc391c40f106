"""`hybridpos bench graph`: lockstep cycles per second of the four node processes with the recorder on.

The rate is measured from the bag itself: the wall receive times (MCAP publish_time) of the first and
the last /clock message, so process start-up and discovery are left out. CPU per process comes from
/proc at the end of the run.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from compensator_node.strategies import StrategySettings
from hybridpos import contract
from hybridpos.config import PROGRAM_DIR, MachineConfig, load_config
from hybridpos.rosengine import run_ros

DEFAULT_PROGRAM = PROGRAM_DIR / "mousehole.ngc"


def lockstep_rate(bag_path: Path) -> tuple[int, float]:
    """(cycles, wall seconds) between the first and the last /clock message of a bag."""
    with open(bag_path, "rb") as f:
        times = [m.publish_time for _, _, m in make_reader(f).iter_messages(topics=[contract.CLOCK.name])]
    return len(times), (times[-1] - times[0]) / contract.NS_PER_S


def bench_graph(program: Path = DEFAULT_PROGRAM, strategy: str = "frequency_split",
                config: MachineConfig | None = None) -> dict[str, Any]:
    config = config or load_config()
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bench.mcap"
        run = run_ros(program, StrategySettings(strategy), config, bag_path=bag)
        cycles, wall_s = lockstep_rate(bag)
    cpu = run.launch.cpu_s
    return {
        "program": program.name, "strategy": strategy, "cycles": cycles, "lockstep_wall_s": round(wall_s, 3),
        "cycles_per_s": round((cycles - 1) / wall_s, 1), "realtime_factor": round(
            (cycles - 1) * config.timing.control_period_s / wall_s, 3),
        "run_wall_s_with_startup": round(run.launch.wall_time_s, 2),
        "cpu_s": {name: round(v, 2) for name, v in cpu.items()},
        "cpu_us_per_cycle": {name: round(1e6 * v / cycles, 1) for name, v in cpu.items()},
    }
