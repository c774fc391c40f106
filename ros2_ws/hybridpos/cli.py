"""The `hybridpos` command line (DESIGN §7).

Every module in hybridpos.commands defines `register(subparsers)`, which adds its subcommand and sets
`func(args) -> int` as the handler. Errors derived from HybridposError print their message (no
traceback) and exit with their code: 2 for bad input, 1 for a failed run.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from hybridpos import __version__, commands
from hybridpos.errors import HybridposError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hybridpos", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"hybridpos {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        importlib.import_module(f"{commands.__name__}.{info.name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except HybridposError as exc:
        print(f"hybridpos {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"hybridpos {args.command}: interrupted", file=sys.stderr)
        return 1
    except BrokenPipeError:  # output piped into e.g. `head`, which closed early
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
