"""What a recorder run by hand asks the running graph for, so its bag is scored and replayed like one of
`hybridpos run`: trajectory_node's `program_file` and `interpreter` (the program attachment), sim_node's
`config_file` (the configuration attachment and its hash) and compensator_node's strategy parameters
(the metadata replay restores). Each node is asked once its parameter services are up; what the command
line gave already is not asked for.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from compensator_node.strategy import StrategySettings, settings_metadata
from hybridpos import contract
from hybridpos.bagwriter import CONFIG_ATTACHMENT, PROGRAM_ATTACHMENT, PROGRAM_NAME_KEY, BagWriter, media_type
from hybridpos.config import load_config
from hybridpos.errors import HybridposError

POLL_PERIOD_S = 0.5
FINISH_WAIT_S = 3.0  # at the end, how long to wait for nodes that have not answered yet


class GraphFacts:
    def __init__(self, node: Node, writer: BagWriter, *, need_program: bool, need_config: bool,
                 need_strategy: bool = True) -> None:
        self._node, self._writer = node, writer
        wanted = {contract.TRAJECTORY: ["program_file", "interpreter"] if need_program else [],
                  contract.SIM: ["config_file"] if need_config else [],
                  contract.COMPENSATOR: [f.name for f in dataclasses.fields(StrategySettings)] if need_strategy else []}
        self._asks = {name: (AsyncParameterClient(node, name), names) for name, names in wanted.items() if names}
        self._futures: dict[str, Any] = {}
        self.missing = set(self._asks)
        self._timer = node.create_timer(POLL_PERIOD_S, self._poll)

    def _poll(self) -> None:
        for name, (client, names) in self._asks.items():
            if name not in self._futures and client.services_are_ready():
                future = client.get_parameters(names)
                future.add_done_callback(lambda f, name=name: self._answered(name, f))
                self._futures[name] = future
        if len(self._futures) == len(self._asks):
            self._timer.cancel()

    def _answered(self, name: str, future: Any) -> None:
        names = self._asks[name][1]
        values = {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values)
                  if v.type}  # type 0: not set on that node
        self.missing.discard(name)
        try:
            self._record(name, values)
        except (OSError, ValueError, HybridposError) as exc:
            self._node.get_logger().warning(f"{name}'s parameters not recorded: {exc}")

    def _record(self, name: str, values: dict[str, Any]) -> None:
        if name == contract.TRAJECTORY and values.get("program_file"):
            program = Path(values["program_file"])
            self._writer.attach(PROGRAM_ATTACHMENT, program.read_bytes(), media_type(program.name))
            self._writer.add_metadata({PROGRAM_NAME_KEY: program.name, "program": program.name,
                                       "interpreter": str(values.get("interpreter", "builtin"))})
        elif name == contract.SIM and values.get("config_file"):
            config = Path(values["config_file"])
            self._writer.attach(CONFIG_ATTACHMENT, config.read_bytes(), media_type(config.name))
            self._writer.add_metadata({"config_hash": load_config(config).config_hash()})
        elif name == contract.COMPENSATOR and values:
            self._writer.add_metadata(settings_metadata(StrategySettings(**values)))

    def finish(self, executor: Any) -> None:
        """Give the nodes that have not answered a little longer, then say what the bag lacks."""
        deadline = time.monotonic() + FINISH_WAIT_S
        while self.missing and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if contract.TRAJECTORY in self.missing:
            self._node.get_logger().warning("no program attached (trajectory_node did not answer): give "
                                            "--program FILE for `hybridpos score` to read the bag")
