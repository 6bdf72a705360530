"""The one rule for the output folder (`--out`) of `benchmark`, `collect` and `train`, and the lock
that keeps two runs out of one folder.

A command may write into a folder that is absent or empty, or one that already holds a run of its
own kind (it resumes it; the command then checks that run's settings). Anything else is refused in
one line: a file, a folder of another kind (a dataset given to `benchmark`), a non-empty folder of
other content (unless the command offers `--overwrite` and it was given), and, whatever was asked,
the filesystem root, the home folder and the checkout this package runs from (or a folder holding
one of them). The check runs before anything is created, so a refused folder is left as it was.
"""

from __future__ import annotations

import dataclasses
import fcntl
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from rope_planning.atomic_files import is_temporary_name
from rope_planning.errors import OutputFolderError, RopePlanningError
from rope_planning.version import checkout_root

LOCK_FILE = ".lock"
RAY_SESSION_DIR = ".ray"  # a private Ray cluster's session files (parallel.RAY_DIR), made before run.json


@dataclasses.dataclass(frozen=True)
class FolderKind:
    """What a command's output folder holds: `name` (in messages) and the files that mark it."""

    name: str
    markers: tuple[str, ...]


BENCHMARK_RUN = FolderKind("benchmark run", ("run.json", "trials.jsonl", "errors.jsonl"))
DATASET = FolderKind("dataset", ("manifest.json",))
TRAINING_RUN = FolderKind("training run", ("config.yaml",))
SUITE = FolderKind("suite", ("suite.json",))
FOLDER_KINDS = (BENCHMARK_RUN, DATASET, TRAINING_RUN, SUITE)


def _home() -> Path | None:
    try:
        return Path.home().resolve()
    except (RuntimeError, KeyError, OSError):  # no HOME and no password entry
        return None


def protected_reason(path: str | Path) -> str | None:
    """Why `path` may never be an output folder (the filesystem root, the home folder, the checkout
    root, or a folder holding one of them), or None."""
    target = Path(path).resolve()
    if target == Path(target.anchor) or target == Path(Path.cwd().anchor).resolve():
        return "the filesystem root"
    home, checkout = _home(), checkout_root()
    for name, folder in (("the home folder", home), ("the rope_planning checkout", checkout)):
        if folder is None:
            continue
        if target == folder:
            return name
        if folder.is_relative_to(target):
            return f"a folder holding {name} ({folder})"
    return None


def _shown(path: Path) -> str:
    """`path` as given, with the folder it resolves to where that differs (".", a link)."""
    real = path.resolve()
    return str(path) if str(path) == str(real) else f"{path} ({real})"


def folder_kind(path: Path) -> FolderKind | None:
    """The kind of run or data folder `path` holds, judged by its marker files; None when none."""
    return next((k for k in FOLDER_KINDS if any((path / m).exists() for m in k.markers)), None)


def _entries(path: Path) -> list[str]:
    """What the folder holds, less a lock file, Ray's session folder and temporary files a killed run left."""
    try:
        names = [p.name for p in path.iterdir()]
    except OSError as e:
        raise OutputFolderError(f"{path} cannot be read ({e.strerror})", path, "another") from None
    return [n for n in names if n not in (LOCK_FILE, RAY_SESSION_DIR) and not is_temporary_name(n)]


def claim_output_folder(out: str | Path, kind: FolderKind, overwrite: bool | None = None) -> str:
    """Check `out` as the output folder of a `kind` run, before anything is written:

    - "new": absent or empty (a lock file or temporary file left by a killed run does not count);
    - "resume": it holds a `kind` run (its marker files); the caller checks that run's settings;
    - "overwrite": other content, and `overwrite` was given (None: the command offers no --overwrite).

    `OutputFolderError`, one line, for anything else: a file, the filesystem root, the home folder,
    the checkout root or a folder holding one (even with `overwrite`), a folder of another kind, or a
    non-empty folder of other content.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputFolderError(f"{out} is a file; a {kind.name} needs a directory", out, "directory")
    why = protected_reason(out)
    if why:
        raise OutputFolderError(f"{_shown(out)} is {why}, never the folder of a {kind.name}", out, "another")
    if not out.exists() or not _entries(out):
        return "new"
    found = folder_kind(out)
    if found == kind:
        return "resume"
    if found is not None:
        raise OutputFolderError(f"{_shown(out)} holds a {found.name}, not a {kind.name}", out, "another")
    if overwrite:
        return "overwrite"
    raise OutputFolderError(f"{_shown(out)} is not empty and holds no {kind.name}", out,
                            "another" if overwrite is None else "empty_or_overwrite")


@contextmanager
def locked(out: Path, what: str) -> Iterator[None]:
    """Hold an exclusive lock on `out`/.lock while the block runs; a second run on the same folder is
    refused in one line ("`out` is in use by another `what`", e.g. "collect run")."""
    with open(out / LOCK_FILE, "a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RopePlanningError(f"{out} is in use by another {what}") from None
        yield
