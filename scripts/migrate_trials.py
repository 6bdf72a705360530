"""Rewrite trials files of an older layout in the current one (rope_planning/benchmark/trial_entry.py),
which is the only one `rope-planning report` and the per-trial exports read:

    python scripts/migrate_trials.py runs/quick_worlds/dragging/trials.jsonl [more files ...]
    python scripts/migrate_trials.py OLD.jsonl --out NEW.jsonl

Per line: a bare record becomes the entry {"scene", "method", "record"} around it (the scene from its
`scene` key, else its scene file's name); `time_s` becomes `time_spent`; an attempt or recovery
count becomes `n_attempts` / `n_recoveries` beside an empty list. Current lines are kept as they are,
so running it twice changes nothing. A file is replaced atomically; a half-written last line is
dropped. Prints what it changed per file.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from rope_planning.atomic_files import atomic_write_text
from rope_planning.benchmark.trial_entry import old_layout
from rope_planning.benchmark.trial_log import TrialLog
from rope_planning.errors import RopePlanningError


def migrate_entry(entry: dict[str, Any]) -> dict[str, Any]:
    """The current-layout entry of one old or current trials line."""
    if old_layout(entry) is None:
        return entry
    if isinstance(entry.get("record"), dict):
        record = dict(entry["record"])
        entry = {k: v for k, v in entry.items() if k != "record"}
    else:
        record, entry = dict(entry), {}
    scene = record.pop("scene", None)  # an old bare record's scene name (no TrialRecord field)
    entry.setdefault("scene", scene or Path(str(record.get("scene_file") or "")).stem)
    entry.setdefault("method", record["method"])
    if "time_s" in record:
        time_s = record.pop("time_s")
        record.setdefault("time_spent", time_s)
    for key in ("attempts", "recoveries"):
        if key in record and not isinstance(record[key], list):
            record[f"n_{key}"], record[key] = int(record[key] or 0), []
    entry["record"] = record
    if old_layout(entry) is not None:
        raise RopePlanningError(f"cannot migrate a trials line: {old_layout(entry)}")
    return entry


def migrate_file(source: Path, out: Path) -> int:
    """Write `source` in the current layout to `out` (may be `source`); returns the lines changed."""
    entries = TrialLog(source).read()
    migrated = [migrate_entry(e) for e in entries]
    atomic_write_text(out, "".join(json.dumps(e, separators=(",", ":"), allow_nan=True) + "\n" for e in migrated))
    return sum(a != b for a, b in zip(entries, migrated))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", type=Path, help="trials .jsonl files (or run folders) to rewrite")
    parser.add_argument("--out", type=Path, help="write the one input here instead of replacing it")
    args = parser.parse_args(argv)
    if args.out and len(args.files) != 1:
        parser.error("--out takes exactly one input file")
    try:
        for f in args.files:
            source = f / "trials.jsonl" if f.is_dir() else f
            if not source.is_file():
                raise RopePlanningError(f"no trials file at {source}")
            changed = migrate_file(source, args.out or source)
            print(f"{source}: {changed} line(s) migrated -> {args.out or source}")
    except (RopePlanningError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
