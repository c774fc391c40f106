"""`hybridpos bench plant`: real-time factor of the plant alone and the cost of one physics step.

The plant is stepped on a moving command (a 5 Hz circle of 10 mm radius in XY, 20 m/s² peak, with a
small Z motion: friction, drives and modes all active) at the configured physics period; the same model
is then stepped by bare `mujoco.mj_step` (no drives, no friction drop, no sensors) for comparison. The
compiled cycle (sim_node.cycle_kernel) is loaded before the timing starts, by one step of a throwaway plant,
and that load is reported on its own (once per process; the first build on a machine compiles it).
Both loops are timed in wall and in CPU time of this process (single-threaded: on a shared machine the CPU
time leaves out the time the process waits for a core, so the ratio is the code's, not the neighbours').
Required (bound rows, hybridpos.bench.bounds): the plant >= 3x real time (wall), and its CPU µs per physics
step <= 3 x bare mj_step's in the same run.
"""

from __future__ import annotations

import math
import time
from typing import Any

import mujoco
import numpy as np

from hybridpos.bench.bounds import judge
from hybridpos.config import MachineConfig, load_config
from hybridpos.pva import Pva, PvaSegment
from sim_node.plant import Plant


def _circle(t_s: float) -> Pva:
    w, r = 2 * math.pi * 5.0, np.array([0.01, 0.01, 0.001])
    c, s = math.cos(w * t_s), math.sin(w * t_s)
    return Pva(r * np.array([c - 1.0, s, s]), r * w * np.array([-s, c, c]), -r * w * w * np.array([c, s, s]))


def bench_plant(config: MachineConfig | None = None, cycles: int = 3000) -> dict[str, Any]:
    """Measured figures: plant real-time factor and µs per physics step, bare mj_step µs per step."""
    config = config or load_config()
    timing = config.timing
    period, steps = timing.control_period_s, timing.physics_steps_per_cycle
    commands = [
        PvaSegment(k * timing.control_period_ns, period, _circle(k * period), _circle((k + 1) * period))
        for k in range(cycles)
    ]
    started = time.perf_counter()
    Plant(config).step(commands[0])
    kernel_load_s = time.perf_counter() - started
    plant = Plant(config)
    started, cpu = time.perf_counter(), time.process_time()
    for command in commands:
        plant.step(command)
    plant_s, plant_cpu_s = time.perf_counter() - started, time.process_time() - cpu

    bare = Plant(config)
    model, data = bare.model, bare.data
    started, cpu = time.perf_counter(), time.process_time()
    for _ in range(cycles * steps):
        mujoco.mj_step(model, data)
    bare_s, bare_cpu_s = time.perf_counter() - started, time.process_time() - cpu
    plant_step_us = plant_s / (cycles * steps) * 1e6
    bare_step_us = bare_s / (cycles * steps) * 1e6
    return {
        "physics_period_s": timing.physics_period_s,
        "control_period_s": period,
        "dofs": int(model.nv),
        "cycles": cycles,
        "first_step_s": round(kernel_load_s, 3),
        "plant": {
            "realtime_factor": round(cycles * period / plant_s, 2),
            "us_per_physics_step": round(plant_step_us, 2),
            "us_per_control_cycle": round(plant_s / cycles * 1e6, 1),
        },
        "bare_mj_step": {
            "realtime_factor": round(cycles * period / bare_s, 2),
            "us_per_physics_step": round(bare_step_us, 2),
        },
        "plant_over_bare": round(plant_step_us / bare_step_us, 2),
        "cpu_us_per_physics_step": {"plant": round(plant_cpu_s / (cycles * steps) * 1e6, 2),
                                    "bare_mj_step": round(bare_cpu_s / (cycles * steps) * 1e6, 2)},
        "plant_over_bare_cpu": round(plant_cpu_s / bare_cpu_s, 2),
        "required": [judge("plant real-time factor", cycles * period / plant_s, lower=3.0, unit="x", digits=2),
                     judge("plant CPU µs per physics step ÷ bare mj_step's", plant_cpu_s / bare_cpu_s, upper=3.0,
                           unit="x", digits=2)],
    }
