"""A run folder's `.running/`: one note per trial in flight (`<pid>.json`, written by the worker,
benchmark/trial_job.py), so a worker process that dies names its trial."""

from __future__ import annotations

import json
import logging
import signal
from pathlib import Path
from typing import Any

log = logging.getLogger("rope_planning.benchmark.runner")  # the runner's messages, under its name


def how_it_died(code: int | None) -> str:
    """A worker's exit status in words (negative: the signal that killed it)."""
    if code is None:
        return "exit status unknown"
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"{name}, e.g. out of memory" if -code == signal.SIGKILL else name
    return f"exit code {code}"


class RunningNotes:
    """The notes folder `folder` of run folder `out`."""

    def __init__(self, out: Path, folder: Path):
        self.out, self.folder = out, folder

    def read(self) -> dict[int, dict[str, Any]]:
        """pid -> the note of the trial that worker runs (unreadable notes left out)."""
        notes = {}
        for f in self.folder.glob("*.json"):
            try:
                notes[int(f.stem)] = json.loads(f.read_text())
            except (ValueError, OSError):
                continue
        return notes

    def clear(self) -> None:
        for f in self.folder.glob("*.json"):
            f.unlink(missing_ok=True)

    def start(self) -> None:
        """Make the folder; notes left by an earlier session that ended abruptly (killed, or a trial that
        crashed the command itself with one worker): say which trials were running, then start clean."""
        self.folder.mkdir(exist_ok=True)
        for note in self.read().values():
            log.warning("%s: the previous session ended while running scene %s (%s) method %s seed %s; it runs again",
                        self.out, note.get("scene"), note.get("scene_path"), note.get("method"), note.get("seed"))
        self.clear()
