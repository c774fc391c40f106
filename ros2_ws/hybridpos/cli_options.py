"""Options shared by several `hybridpos` commands: the machine file and a scenario over it."""

from __future__ import annotations

import argparse
from pathlib import Path

from hybridpos.config import DEFAULT_CONFIG, MachineConfig, load_config, load_scenario
from trajectory_node.gcode import INTERPRETERS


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
