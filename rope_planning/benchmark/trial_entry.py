"""The one schema of a `trials.jsonl` line, as the runner writes it (docs/benchmark.md): an object
with `scene`, `method` (and `task`, `seed`, `budget_s`, `wall_s`, `worker`, `finished`) and `record`,
the trial's `planning.TrialRecord.to_dict()` (`time_spent`, the `attempts` and `recoveries` lists).

Files of an older layout (a bare record without the entry around it, `time_s` for `time_spent`,
counts in place of the attempt and recovery lists) are refused in one line that names
scripts/migrate_trials.py, which rewrites them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rope_planning.benchmark.trial_log import TrialLog
from rope_planning.errors import RopePlanningError

MIGRATE = "python scripts/migrate_trials.py"


class OldTrialsFormat(RopePlanningError):
    """A trials file written in an older layout."""


def old_layout(entry: dict[str, Any]) -> str | None:
    """What marks `entry` as an older layout, or None for a current entry."""
    record = entry.get("record")
    if not isinstance(record, dict):
        return "a bare record, not a benchmark entry holding one"
    if "scene" not in entry or "method" not in entry:
        return "an entry without 'scene' or 'method'"
    if "time_s" in record:
        return "'time_s' (now 'time_spent')"
    for key in ("attempts", "recoveries"):
        if key in record and not isinstance(record[key], list):
            return f"'{key}' as a count (now the list of them)"
    return None


def entry_record(entry: dict[str, Any], where: str) -> dict[str, Any]:
    """The trial record of a current entry; OldTrialsFormat (one line, naming the migration) otherwise."""
    why = old_layout(entry)
    if why is not None:
        raise OldTrialsFormat(f"{where}: an old trials format ({why}); rewrite the file with {MIGRATE} FILE")
    return entry["record"]


def read_entries(file: str | Path) -> list[dict[str, Any]]:
    """Every complete entry of a trials file, in file order; refuses the file if any entry is old."""
    entries = TrialLog(file).read()
    for i, entry in enumerate(entries, start=1):
        entry_record(entry, f"{file} entry {i}")
    return entries


def count(record: dict[str, Any], key: str) -> int:
    """`n_<key>` of a record (TrialRecord.to_dict writes it), else the length of its `key` list."""
    return int(record[f"n_{key}"]) if f"n_{key}" in record else len(record.get(key) or [])
