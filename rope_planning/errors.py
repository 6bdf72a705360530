"""User-facing errors: the CLI prints these as one line and exits non-zero.

Errors below the CLI state facts only; where the user fixes one by changing an option, the error
carries what would resolve it (`OutputFolderError.remedy`, ...) and the CLI words that as advice
naming its own flags (cli/error_advice.py)."""

from __future__ import annotations

from pathlib import Path

# What resolves an unusable output folder, for the caller to word (cli/error_advice.py):
OUTPUT_REMEDIES = (
    "directory",  # the path is a file: give a directory
    "new",  # use a new folder
    "same_or_new",  # resume with the same settings, or use a new folder
    "another_or_delete",  # another folder, or delete this one
    "another",  # another folder
    "empty_or_overwrite",  # an empty folder, or overwrite this one
    "another_or_overwrite",  # another folder, or overwrite this one
)


class RopePlanningError(Exception):
    """Base of errors caused by the user's input (files, names, shapes), not by a bug."""


class OutputFolderError(RopePlanningError):
    """An output folder that cannot be used as asked: `path` (the folder, or the file in it at fault)
    and `remedy` (one of OUTPUT_REMEDIES)."""

    def __init__(self, message: str, path: str | Path, remedy: str):
        if remedy not in OUTPUT_REMEDIES:
            raise ValueError(f"unknown remedy {remedy!r}")
        super().__init__(message)
        self.path = Path(path)
        self.remedy = remedy
