"""`rope-planning` command line: one subcommand module per verb, each with `add_parser(subparsers)`.

Errors: a user error (`RopePlanningError` and subclasses, a bad flag, a file system error such as a
full disk or a folder where a file was expected, running out of memory) is one line
``rope-planning CMD: error: ...`` and exit code 1. Anything else is a bug in the package: its
traceback, a line saying so, and exit code 2. Ctrl-C exits 130, SIGTERM 143 (see `termination`).
"""

from __future__ import annotations

import argparse
import errno
import importlib
import logging
import os
import sys
import traceback
from typing import NoReturn

from rope_planning.cli.arg_types import output_folders_exist, outputs_apart_from_inputs
from rope_planning.cli.termination import Terminated, sigterm_stops
from rope_planning.cli.error_advice import cli_message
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
    "rope_planning.cli.check_cmd",
    "rope_planning.cli.shipped_cmd",
)

EXIT_USER_ERROR = 1
EXIT_BUG = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # 128 + SIGTERM, what a shell reports for a process killed by SIGTERM

# File system errors caused by the user's paths or machine (not by the package): one line, exit 1.
USER_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM,
                         errno.EISDIR, errno.ENOTDIR, errno.ENOENT, errno.EEXIST, errno.ENAMETOOLONG,
                         errno.ELOOP, errno.ENOTEMPTY, errno.EMFILE, errno.ENFILE, errno.EIO, errno.EXDEV})


class UsageError(RopePlanningError):
    """A command line argparse refused (unknown flag, missing or invalid value); the message is the
    whole line to print."""


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Appends "(default: X)" to each flag's help, unless the help names its default already or there
    is none to show (None: the help says what happens without the flag; a switch's False)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (not action.option_strings or "default" in text or default is None or default is False
                or default is argparse.SUPPRESS or isinstance(action, (argparse._HelpAction, argparse._VersionAction))):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, (list, tuple)) else "%(default)s"
        return f"{text} (default: {shown})" if text else f"(default: {shown})"


class CliParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit code 1, like every other user error
    (argparse's own prints the usage too and exits 2); every flag's help shows its default."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", DefaultsHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: error: {message} (see {self.prog} --help)")


def build_parser() -> argparse.ArgumentParser:
    parser = CliParser(
        prog="rope-planning",
        description="Plan rope manipulation in clutter with learned dynamics, and know where not to trust them.")
    parser.add_argument("--version", action="version", version=f"rope_planning {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging and full tracebacks")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")  # subparsers are CliParsers too
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def _quiet_exit(code: int) -> NoReturn:
    """Exit without running interpreter teardown (hides nanobind 'leaked' reports from OMPL)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def user_error_message(e: BaseException) -> str | None:
    """The one-line message of an exception that is the user's to fix, or None for a bug."""
    if isinstance(e, RopePlanningError):
        return cli_message(e)
    if isinstance(e, OSError) and e.errno in USER_ERRNOS:
        where = ": ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
        return f"{e.strerror or e}" + (f": {where}" if where else "")
    if isinstance(e, MemoryError):
        return "out of memory" + (f": {e}" if str(e) else "")
    return None


def command_parser(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.ArgumentParser:
    """The (sub-)subparser that parsed `args` (`train dynamics` -> the `dynamics` parser)."""
    while True:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        name = getattr(args, subs[0].dest, None) if subs else None
        if name is None or name not in subs[0].choices:
            return parser
        parser = subs[0].choices[name]


def run_command(args: argparse.Namespace) -> int:
    """Run the parsed command; map its exceptions to one line and an exit code."""
    prefix = f"rope-planning {args.command}"
    try:
        with sigterm_stops(prefix):
            return int(args.func(args) or 0)
    except Terminated:
        print(f"{prefix}: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as e:  # noqa: BLE001 (every exception is either reported in one line or as a bug)
        message = user_error_message(e)
        if args.verbose or message is None:
            traceback.print_exc()
        if message is None:
            print(f"{prefix}: internal error ({type(e).__name__}): this is a bug in rope_planning, not in "
                  "your input; please report it with the traceback above", file=sys.stderr)
            return EXIT_BUG
        print(f"{prefix}: error: {message}", file=sys.stderr)
        return EXIT_USER_ERROR


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as e:
        print(e, file=sys.stderr)
        code = EXIT_USER_ERROR
    else:
        logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(message)s")
        command = command_parser(parser, args)
        clash = outputs_apart_from_inputs(args, command)
        clash = clash or (getattr(args, "func", None) and output_folders_exist(args, command))
        if not getattr(args, "func", None):
            parser.print_help()
            code = 2
        elif clash:
            print(f"rope-planning {args.command}: error: {clash}", file=sys.stderr)
            code = EXIT_USER_ERROR
        else:
            code = run_command(args)
    if argv is None:
        _quiet_exit(code)
    return code


if __name__ == "__main__":
    main()
