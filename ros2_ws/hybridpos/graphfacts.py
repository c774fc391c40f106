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

import rclpy
from rclpy._rclpy_pybind11 import RCLError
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


def _plain(value: Any) -> Any:
    """A parameter value as the StrategySettings field holds it (arrays as tuples)."""
    return value if isinstance(value, (bool, int, float, str)) else tuple(value)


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
        for name, (client, _names) in self._asks.items():
            if name not in self._futures and client.services_are_ready():
                future = client.list_parameters()  # then only what it declares: an unknown name empties the answer
                future.add_done_callback(lambda f, name=name: self._listed(name, f))
                self._futures[name] = future
        if len(self._futures) == len(self._asks):
            self._timer.cancel()

    def _listed(self, name: str, future: Any) -> None:
        client, names = self._asks[name]
        declared = set(future.result().result.names)
        asked = [n for n in names if n in declared]
        client.get_parameters(asked).add_done_callback(lambda f: self._answered(name, asked, f))

    def _answered(self, name: str, names: list[str], future: Any) -> None:
        """(In a done callback: an exception here would be swallowed, so every failure is logged.)"""
        self.missing.discard(name)
        try:
            values = {n: _plain(parameter_value_to_python(v)) for n, v in zip(names, future.result().values)}
            self._record(name, values)
        except (OSError, ValueError, TypeError, HybridposError) as exc:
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
        while self.missing and rclpy.ok() and time.monotonic() < deadline:  # not after SIGINT/SIGTERM
            try:
                executor.spin_once(timeout_sec=0.05)
            except RCLError:  # a signal shut the context down meanwhile
                break
        if contract.TRAJECTORY in self.missing:
            self._node.get_logger().warning("no program attached (trajectory_node did not answer): give "
                                            "--program FILE for `hybridpos score` to read the bag")
