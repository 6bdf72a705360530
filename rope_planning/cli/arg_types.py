"""argparse `type=` callables that refuse bad values while the command line is parsed.

Each raises `argparse.ArgumentTypeError`, which the CLI prints as one line
``rope-planning CMD: error: argument --flag: ...`` before anything is loaded, planned or written.

- numbers: `finite_float`, `positive_float`, `nonnegative_float`, `probability`, `positive_int`,
  `nonnegative_int` (NaN and +-inf are never accepted: ``float("nan")`` parses, and every
  comparison with it is False, so a later ``x <= 0`` check would let it through);
- paths: `input_file` (an existing regular file, optionally capped in size), `input_path` (a file or
  folder read, checked by the command), `output_file` (not a folder; its nearest existing parent is a
  writable folder), `output_file_of(".png", ".svg")` (the same, ending in one of these), `output_dir`.
  They return `InputPath` / `OutputPath`, so that after parsing `outputs_apart_from_inputs` can refuse an
  output that is one of the command's inputs (or an existing file inside an input folder): `view --scene
  s.json --html s.json` would replace the scene; and `output_folders_exist` refuses an output whose folder
  does not exist, in a command given `add_mkdir` (its `--mkdir` creates the folder instead);
- names: `task_name` (a registered task), `host` (an address to listen on).
"""

from __future__ import annotations

import argparse
import fnmatch
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

_ConcretePath = type(Path())  # PosixPath or WindowsPath: what a Path subclass must derive from before 3.12


class InputPath(_ConcretePath):
    """A path the command reads (returned by `input_file`, `input_path`)."""


class OutputPath(_ConcretePath):
    """A path the command writes (returned by `output_file`, `output_dir`)."""


MAX_SCENE_BYTES = 4_000_000  # a scene with 1,000 obstacles is ~150 kB; cap what json.loads is given


def finite_float(text: str) -> float:
    """A float that is neither NaN nor infinite."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def _checked(parse: Callable[[str], float], ok: Callable[[float], bool], must: str, doc: str) -> Callable:
    """A type that parses with `parse` and refuses values for which `ok` is false ("must {must}")."""

    def check(text: str):
        value = parse(text)
        if not ok(value):
            raise argparse.ArgumentTypeError(f"must {must}, got {text!r}")
        return value
    check.__doc__ = doc
    return check


positive_float = _checked(finite_float, lambda v: v > 0, "be positive", "A finite float > 0.")
nonnegative_float = _checked(finite_float, lambda v: v >= 0, "be zero or positive", "A finite float >= 0.")
probability = _checked(finite_float, lambda v: 0.0 <= v <= 1.0, "be in [0, 1]", "A float in [0, 1].")
positive_int = _checked(_int, lambda v: v >= 1, "be at least 1", "An integer >= 1.")
nonnegative_int = _checked(_int, lambda v: v >= 0, "be zero or positive", "An integer >= 0.")


def input_file(max_bytes: int | None = None) -> Callable[[str], Path]:
    """A type for a file that must exist, be a regular file (not a folder) and hold at most
    `max_bytes` (None: any size)."""

    def check(text: str) -> Path:
        path = Path(text)
        if not path.exists():
            raise argparse.ArgumentTypeError(f"file not found: {text}")
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text} is a folder, expected a file")
        if not path.is_file():
            raise argparse.ArgumentTypeError(f"{text} is not a regular file")
        if max_bytes is not None and path.stat().st_size > max_bytes:
            raise argparse.ArgumentTypeError(f"{text} holds {path.stat().st_size / 1e6:.1f} MB, more than the "
                                             f"{max_bytes / 1e6:g} MB such a file may hold")
        return InputPath(text)

    check.__name__ = "input_file"
    return check


def output_file(text: str) -> Path:
    """A file path to write: not an existing folder, and its nearest existing parent is a folder
    this process can create files in (tested by creating and removing a temporary file there,
    which also catches read-only file systems, where `os.access` says yes to root)."""
    path = Path(text)
    if not text or path.is_dir() or text.endswith(os.sep):
        raise argparse.ArgumentTypeError(f"{text!r} is a folder, expected a file name")
    if path.exists() and not path.is_file():
        raise argparse.ArgumentTypeError(f"{text} exists and is not a regular file")
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"cannot write {text}: {parent} is a file, not a folder")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"cannot write {text}: permission denied")
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as e:
        raise argparse.ArgumentTypeError(f"cannot write {text}: {e.strerror} ({parent})") from None
    return OutputPath(text)


def output_file_of(*suffixes: str) -> Callable[[str], Path]:
    """A type for an `output_file` whose name ends in one of `suffixes` (".png"; any case), so that a wrong
    extension is refused before any computing (`report --plot x.jpg`)."""
    allowed = suffixes[0] if len(suffixes) == 1 else ", ".join(suffixes[:-1]) + " or " + suffixes[-1]

    def check(text: str) -> Path:
        if not text.lower().endswith(tuple(s.lower() for s in suffixes)):
            raise argparse.ArgumentTypeError(f"must end in {allowed}, got {text!r}")
        return output_file(text)

    check.__name__ = "output_file"
    return check


def add_mkdir(parser: argparse.ArgumentParser) -> None:
    """Give a command that writes files `--mkdir`: without it, an output whose folder does not exist is
    refused before any work (`output_folders_exist`)."""
    parser.add_argument("--mkdir", action="store_true",
                        help="create the missing folders of the outputs named (without it a missing folder is "
                             "an error, so that a typo in a path does not write somewhere unexpected)")


def output_folders_exist(args: argparse.Namespace, parser: argparse.ArgumentParser) -> str | None:
    """In a command given `add_mkdir`: one line naming the first output (file or folder) whose folder does not
    exist, or None when all exist; with `--mkdir` the missing folders are created instead. Commands without
    `--mkdir` (benchmark, collect, train: their `--out` run folders are created by design) are not checked."""
    if not hasattr(args, "mkdir"):
        return None
    for flag, out in flagged_paths(args, parser, OutputPath):
        folder = out.absolute().parent
        if folder.exists():
            continue
        if not args.mkdir:
            return f"{flag} {out}: folder {out.parent} does not exist; create it, or give --mkdir to have it created"
        folder.mkdir(parents=True, exist_ok=True)
    return None


def task_name(text: str) -> str:
    """The name of a registered task."""
    from rope_planning.tasks import task_names

    if text not in task_names():
        raise argparse.ArgumentTypeError(f"unknown task {text!r} (choose from {', '.join(task_names())})")
    return text


def host(text: str) -> str:
    """A non-empty host name or address to listen on (checked for real when the server starts)."""
    if not text.strip() or any(c.isspace() for c in text):
        raise argparse.ArgumentTypeError(f"not a host name or address: {text!r}")
    return text


def output_dir(text: str) -> Path:
    """A folder to create or write into: not an existing file, and the folder (or its nearest
    existing parent) is one this process can create files in."""
    path = Path(text)
    if not text:
        raise argparse.ArgumentTypeError("empty folder name")
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, expected a folder")
    parent = path.absolute()
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"cannot create {text}: {parent} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as e:
        raise argparse.ArgumentTypeError(f"cannot write into {text}: {e.strerror} ({parent})") from None
    return OutputPath(text)


def input_path(text: str) -> InputPath:
    """A file or folder the command reads (a dataset, a run, a suite); the command checks what it holds."""
    if not text:
        raise argparse.ArgumentTypeError("empty path")
    return InputPath(text)


# the files the package keeps in its folders (datasets, runs, suites, model runs): never an output's target
RECORD_FILES = ("run.json", "trials.jsonl", "errors.jsonl", "manifest.json", "suite.json", "config.yaml",
                "metrics.jsonl", "model.safetensors", "chunk_*.npz", "scene_*.json")


def _flag(action: argparse.Action) -> str:
    return action.option_strings[-1] if action.option_strings else action.metavar or action.dest.upper()


def flagged_paths(args: argparse.Namespace, parser: argparse.ArgumentParser, kind: type) -> list[tuple[str, Path]]:
    """(flag, path) of every parsed value of `kind` (`InputPath`, `OutputPath`; lists included), in
    argument order; `parser`: the (sub)parser that parsed `args`, for the flags' names."""
    flags = {a.dest: _flag(a) for a in parser._actions}
    found = []
    for key, value in vars(args).items():
        values = value if isinstance(value, (list, tuple)) else [value]
        found += [(flags.get(key, key), v) for v in values if isinstance(v, kind)]
    return found


def outputs_apart_from_inputs(args: argparse.Namespace, parser: argparse.ArgumentParser) -> str | None:
    """One line naming the first output of the parsed command that is one of its inputs, another of its
    outputs, or one of the record files of an input folder (writing it would destroy what the command
    reads); None when all are apart. A new file in an input folder (`report R --html R/report.html`) is
    allowed. `parser`: the (sub)parser that parsed `args`, for the flags' names."""
    inputs = [(flag, p.resolve()) for flag, p in flagged_paths(args, parser, InputPath)]
    written: dict[Path, str] = {}
    for out_flag, out in flagged_paths(args, parser, OutputPath):
        target = out.resolve()
        if target in written:
            return (f"{out_flag} {out} is also written as {written[target]}; one would replace "
                    "the other: give each output its own path")
        written[target] = out_flag
        for flag, source in inputs:
            inside = (source.is_dir() and target.is_file() and target.is_relative_to(source)
                      and any(fnmatch.fnmatch(target.name, pattern) for pattern in RECORD_FILES))
            if target == source or inside:
                what = (f"is also an input of this command ({flag})" if target == source
                        else f"is a record file of {flag} {source}, which this command reads")
                return (f"{out_flag} {out} {what}; writing it would destroy what the command "
                        "reads: choose another output path")
    return None
