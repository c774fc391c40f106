"""Options shared by several `hybridpos` commands (and processes): the machine file and a scenario over it,
the G-code interpreter, the live view's address."""

from __future__ import annotations

import argparse
from pathlib import Path

from hybridpos.config import DEFAULT_CONFIG, MachineConfig, load_config, load_scenario
from trajectory_node.gcode import INTERPRETERS

LIVE_VIEW_HOST, LIVE_VIEW_PORT = "127.0.0.1", 8765  # Foxglove's default WebSocket port, this machine only


def add_config_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=Path, help="YAML of configuration overrides (same keys as the config)")
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="machine configuration YAML")


def config_from_args(args: argparse.Namespace) -> MachineConfig:
    """The machine file, with the scenario's overrides when one is given (both validated by one loader)."""
    return load_scenario(args.scenario, args.config) if args.scenario else load_config(args.config)


def add_interpreter_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--interpreter", choices=INTERPRETERS, default="builtin",
                        help="builtin: our G-code parser (default, fast); linuxcnc: LinuxCNC's own interpreter "
                             "(expressions, parameters, O-words; fetched into ~/.cache/hybridpos on first use)")


def add_live_view_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--foxglove", type=int, nargs="?", const=LIVE_VIEW_PORT, metavar="PORT",
                        help=f"serve the running graph to Foxglove over WebSocket (default port {LIVE_VIEW_PORT}): "
                             "Open connection -> ws://127.0.0.1:PORT (ROS engine)")
    parser.add_argument("--foxglove-host", default=LIVE_VIEW_HOST, metavar="ADDRESS",
                        help=f"address the live view binds (default: {LIVE_VIEW_HOST}, this machine only)")
