"""Options shared by several `hybridpos` commands: the machine file and a scenario over it."""

from __future__ import annotations

import argparse
from pathlib import Path

from hybridpos.config import DEFAULT_CONFIG, MachineConfig, load_config, load_scenario


def add_config_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=Path, help="YAML of configuration overrides (same keys as the config)")
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="machine configuration YAML")


def config_from_args(args: argparse.Namespace) -> MachineConfig:
    """The machine file, with the scenario's overrides when one is given (both validated by one loader)."""
    return load_scenario(args.scenario, args.config) if args.scenario else load_config(args.config)
