"""`rope-planning` command line: one subcommand module per verb, each with `add_parser(subparsers)`."""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys

from rope_planning.errors import RopePlanningError
from rope_planning.version import __version__

# Each module defines add_parser(subparsers) that registers one or more subcommands and sets
# `func(args) -> int` on them. Order = order in --help.
COMMAND_MODULES = (
    "rope_planning.cli.scene_cmd",
    "rope_planning.cli.collect_cmd",
    "rope_planning.cli.view_cmd",
    "rope_planning.cli.train_cmd",
    "rope_planning.cli.evaluate_cmd",
    "rope_planning.cli.plan_cmd",
    "rope_planning.cli.demo_cmd",
    "rope_planning.cli.benchmark_cmd",
    "rope_planning.cli.report_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rope-planning",
        description="Plan rope manipulation in clutter with learned dynamics, and know where not to trust them.")
    parser.add_argument("--version", action="version", version=f"rope_planning {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging and full tracebacks")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def _quiet_exit(code: int) -> None:
    """Exit without running interpreter teardown (hides nanobind 'leaked' reports from OMPL)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        code = int(args.func(args) or 0)
    except (RopePlanningError, ValueError, FileNotFoundError, KeyError) as e:
        if args.verbose:
            raise
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"rope-planning {args.command}: error: {msg}", file=sys.stderr)
        code = 1
    except KeyboardInterrupt:
        print(f"rope-planning {args.command}: interrupted", file=sys.stderr)
        code = 130
    if argv is None:
        _quiet_exit(code)
    return code


if __name__ == "__main__":
    main()
