"""The ROS engine: one run of a program through the full node graph, recorded to MCAP.

The program is parsed and planned here first (bad input fails before any process starts, exit 2) to
know the run's last cycle; every node gets its resolved configuration file (hybridpos.config.node_config:
the controller side without the scenario's variations and faults) and that stop time (`plan_graph`). Both
live in a temporary folder that is removed on every exit path (a failed run's logs are kept:
hybridpos.run_failure).
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from compensator_node.registry import models_metadata
from compensator_node.strategy import StrategySettings, node_parameters, settings_metadata
from hybridpos import contract
from hybridpos.config import MACHINE_NODES, MachineConfig, node_config
from hybridpos.engine import last_cycle
from hybridpos.launcher import Graph, LaunchResult, namespace_args
from hybridpos.output_path import writable_file
from trajectory_node.gcode import program_reader
from trajectory_node.planner import plan_sections

RUN_TIMEOUT_MARGIN_S = 120.0


@dataclass(frozen=True)
class RosRun:
    bag_path: Path | None
    cycles: int
    simulated_time_s: float
    launch: LaunchResult
    outcome: tuple[str, str] | None = None  # (outcome, message) as the recorder saw the run (hybridpos.outcome)


def write_node_configs(config: MachineConfig, directory: Path) -> dict[str, Path]:
    """Each node's configuration file in `directory`: config.yaml (all of it, attached to the bag) for the
    machine's nodes, controller.yaml for the controller side."""
    files = {}
    for node in contract.NODES:
        path = directory / ("config.yaml" if node in MACHINE_NODES else "controller.yaml")
        path.write_text(node_config(config, node).to_yaml())
        files[node] = path
    return files


@dataclass(frozen=True)
class GraphPlan:
    """What the nodes of one run are given: parameters per node, the run's last cycle, the resolved
    configuration (the machine's nodes' file, attached to the bag) and the bag's metadata."""

    params: dict[str, dict[str, object]]
    k_last: int
    config_file: Path
    metadata: dict[str, str]


def plan_graph(program_path: Path, settings: StrategySettings, config: MachineConfig, run_dir: Path, *,
               mode: str | None = None, interpreter: str = "builtin", extra_subscribers: int = 1) -> GraphPlan:
    """Parse and plan the program (bad input fails here, exit 2) and write the nodes' configuration files
    into `run_dir`."""
    reader = program_reader(program_path, travel=config.travel, kerf_widths_m=config.kerf.kerf_width_m,
                            interpreter=interpreter)
    duration_s = 0.0
    for section in plan_sections(reader, config.path_limits):  # streamed: bounded memory on a long program
        duration_s = section.duration_s
    if reader.errors:
        raise reader.errors[0]
    k_last = last_cycle(duration_s, config)
    stop_time_s = k_last * config.timing.control_period_s
    config_files = write_node_configs(config, run_dir)
    common = {"stop_time_s": stop_time_s, "extra_subscribers": extra_subscribers, "use_sim_time": True}
    params: dict[str, dict[str, object]] = {
        contract.SIM: {**common, **({"mode": mode} if mode else {})},
        contract.TRAJECTORY: {**common, "program_file": str(program_path.resolve()), "interpreter": interpreter},
        contract.COMPENSATOR: {**common, **node_parameters(settings)},
        contract.SCANNER: common,
    }
    for node, path in config_files.items():
        params[node] = {"config_file": str(path), **params[node]}
    metadata = {"engine": "ros", **settings_metadata(settings),
                **models_metadata(settings, node_config(config, contract.COMPENSATOR)),
                "contract_version": str(contract.CONTRACT_VERSION), "program": reader.name,
                "config_hash": config.config_hash(), "interpreter": interpreter}
    return GraphPlan(params, k_last, config_files[contract.SIM], metadata)


def run_ros(program_path: str | Path, settings: StrategySettings, config: MachineConfig, *,
            bag_path: Path | None, mode: str | None = None, interpreter: str = "builtin",
            live_view: tuple[str, int] | None = None, namespace: str = "", user_ros_args: Sequence[str] = (),
            domain_id: int | None = None, node_args: dict[str, list[str]] | None = None,
            helpers: dict[str, list[str]] | None = None) -> RosRun:
    """Run the graph to the program's end plus the settle time; the bag (if any) is closed on return.
    `live_view` = (host, port) serves the run to Foxglove (hybridpos.live_view); the graph starts once the live
    view is subscribed too, so it shows the run from its first cycle. `namespace` runs the machine (nodes,
    recorder, live view) under it; `user_ros_args` (`-p`, `--params-file FILE`, remaps) go to every node after
    ours, so they win; the compensator's parameters are then recorded as the node has them (asked by the
    recorder), not as `settings` says. `domain_id`: that ROS domain instead of a private one. `node_args` and
    `helpers` go to the launcher (hybridpos.launcher.Graph: remaps, the ROS engine's test fixtures)."""
    program_path = Path(program_path)
    if bag_path is not None:
        writable_file(bag_path, "bag")
    with tempfile.TemporaryDirectory(prefix="hybridpos-run-") as tmp:  # removed on every exit path
        run_dir = Path(tmp)
        plan = plan_graph(program_path, settings, config, run_dir, mode=mode, interpreter=interpreter,
                          extra_subscribers=1 if live_view is None else 2)
        metadata = dict(plan.metadata)
        if user_ros_args:
            for key in settings_metadata(settings):
                metadata.pop(key, None)
        outcome_file = run_dir / "outcome.json"
        recorder = ["--end-stamp-ns", str(contract.stamp_ns(plan.k_last, config.timing.control_period_ns)),
                    "--outcome-out", str(outcome_file)]
        if bag_path is None:
            recorder.append("--no-write")
        else:
            recorder += ["--out", str(bag_path), "--program", str(program_path.resolve()),
                         "--attach", f"config={plan.config_file}"]
        for key, value in metadata.items():
            recorder += ["--metadata", f"{key}={value}"]
        ns = namespace_args(namespace)
        recorder += ["--ros-args", *ns] if ns else []
        stop_time_s = plan.k_last * config.timing.control_period_s
        timeout_s = RUN_TIMEOUT_MARGIN_S + config.timing.startup_timeout_s + 100.0 * stop_time_s
        viewer = None if live_view is None else ["--host", live_view[0], "--port", str(live_view[1]),
                                                 *(["--ros-args", *ns] if ns else [])]
        extra = {node: [*ns, *user_ros_args, *(node_args or {}).get(node, [])] for node in contract.NODES}
        launch = Graph(plan.params, recorder, run_dir / "logs", bag_path, live_view_args=viewer, node_args=extra,
                       helpers=helpers).run(timeout_s, domain_id)
        outcome = json.loads(outcome_file.read_text()) if outcome_file.is_file() else None
    return RosRun(bag_path, plan.k_last + 1, stop_time_s, launch,
                  None if outcome is None else (outcome["outcome"], outcome["message"]))
