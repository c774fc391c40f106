"""A recorder started by hand beside the graph, given nothing but --out: it asks the running nodes for the
program, the configuration and the strategy, so `hybridpos score` and `replay` read its bag like a run's."""

from __future__ import annotations

import json
from pathlib import Path

from compensator_node.strategy import StrategySettings
from hybridpos import cli, contract
from hybridpos.bagio import open_bag
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.launcher import Graph
from hybridpos.rosengine import plan_graph

PROGRAM = PROGRAM_DIR / "corner_r5.ngc"


def test_a_bag_recorded_by_hand_gets_the_graphs_program_and_is_scored(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    config = load_config()
    plan = plan_graph(PROGRAM, StrategySettings("frequency_split", cutoff_frequency_hz=4.0), config, tmp_path)
    bag = tmp_path / "by_hand.mcap"
    end_ns = contract.stamp_ns(plan.k_last, config.timing.control_period_ns)
    Graph(plan.params, ["--out", str(bag), "--end-stamp-ns", str(end_ns)], tmp_path / "logs").run(timeout_s=300)
    info = open_bag(bag)
    assert info.attachment_text("program") == PROGRAM.read_text()
    assert info.attachment_text("config") == plan.config_file.read_text()
    assert info.metadata["program_name"] == PROGRAM.name and info.metadata["interpreter"] == "builtin"
    assert (info.metadata["strategy"], info.metadata["cutoff_frequency_hz"]) == ("frequency_split", "4.0")
    assert info.metadata["config_hash"] == config.config_hash()
    assert cli.main(["score", str(bag), "--json"]) == 0
    score = json.loads(capsys.readouterr().out)
    assert score["program_name"] == PROGRAM.name and score["contour"]["max_m"] > 0
