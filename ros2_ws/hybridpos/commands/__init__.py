"""One module per `hybridpos` subcommand; each defines `register(subparsers)` (see hybridpos.cli)."""
